"""Reference solution of notebook 01's second exercise: the surrogate's auto-regressive training loss."""
import torch


def surrogate_loss(surrogate, obs, act, warmup, weights):
    with torch.no_grad():  # the warm-up: N_i - 1 real pairs set h, no gradient
        h = surrogate.filter(obs[:, : warmup - 1], act[:, : warmup - 1])
    o, predictions = obs[:, warmup - 1], []
    for k in range(act.shape[1] - warmup + 1):
        h, o = surrogate.step(h, o, act[:, warmup - 1 + k])  # eq. (1), the prediction fed back
        predictions.append(o)
    error = torch.stack(predictions, 1) - obs[:, warmup:]  # o_{t+1} against the measured o_{t+1}
    return (error ** 2 * weights).sum(-1).mean()
