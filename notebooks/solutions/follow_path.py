"""Reference solution of notebook 00's second exercise: drive the robot along planned motor lengths."""
import torch


def follow_path(robot, path_mm):
    path = torch.as_tensor(path_mm, dtype=torch.float64)
    measured = robot.last_observation[:, :9]  # the motor lengths the robot reports now, mm
    tips = []
    for t in range(len(path) - 1):
        action = (path[t + 1] - measured) / robot.params.dt_s  # reach the next planned point in one step, mm/s
        measured = robot.step(action)[:, :9]  # the robot applies the action constraint itself
        tips.append(robot.true_pose()[:, :3])
    return torch.stack(tips, 1)
