"""An honest answer to chapter 3's homework."""
import numpy as np

from wdail_np.imitation.double_backprop import input_gradient, input_gradient_backward


def gradient_penalty(g, lam=1.0):
    norm = np.sqrt(np.sum(g * g, axis=1, keepdims=True))
    P = lam * float(np.mean((norm - 1.0) ** 2))
    return P, (2.0 * lam / g.shape[0]) * (norm - 1.0) * g / np.maximum(norm, 1e-12)


def wgan_gp_loss(net, params, x_expert, x_policy, x_hat, lam=10.0, wd_loss="wd"):
    nE, nP = x_expert.shape[0], x_policy.shape[0]
    D, cache = net.forward(params, np.concatenate([x_expert, x_policy]))
    d_e, d_p = float(np.mean(D[:nE])), float(np.mean(D[nE:]))
    dD = np.concatenate([np.full((nE, 1), -1.0 / nE), np.full((nP, 1), 1.0 / nP)])
    _, grads = net.backward(dD, cache, need_dx=False)
    gp, gnorm = 0.0, 0.0
    if x_hat is not None and lam != 0:
        g, gcache = input_gradient(net, params, x_hat)
        gp, dg = gradient_penalty(g, 1.0)
        _, ggrads = input_gradient_backward(dg, gcache)
        grads = {k: grads[k] + lam * ggrads[k] for k in grads}
        gnorm = float(np.mean(np.linalg.norm(g, axis=1)))
    w = d_e - d_p
    parts = {"w_estimate": w, "gp": gp, "input_grad_norm": gnorm, "d_expert": d_e, "d_policy": d_p}
    return -w + lam * gp, parts, grads
