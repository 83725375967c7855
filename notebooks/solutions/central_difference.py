"""Reference solution of notebook 02's second exercise: a directional derivative by central differences."""


def central_difference(objective, theta, direction, eps):
    return (objective(theta + eps * direction) - objective(theta - eps * direction)) / (2 * eps)
