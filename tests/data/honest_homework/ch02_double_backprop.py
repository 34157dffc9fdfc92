"""An honest answer to chapter 2's homework."""
import numpy as np

from wdail_np.imitation.double_backprop import InputGradCache


def input_gradient(net, params, x):
    acts = net.activations()
    hs, zs, h = [], [], x
    for l, act in enumerate(acts):
        z = h @ params[f"W{l}"] + params[f"b{l}"]
        hs.append(h)
        zs.append(z)
        h = act.f(z)
    L = len(acts)
    us, ss = [None] * (L + 1), [None] * L
    us[L] = np.ones_like(h)
    for l in reversed(range(L)):
        ss[l] = us[l + 1] * acts[l].df(zs[l])
        us[l] = ss[l] @ params[f"W{l}"].T
    return us[0], InputGradCache(hs, zs, ss, us, params, acts, h[:, 0])


def input_gradient_backward(dg, cache):
    hs, zs, ss, us, params, acts = cache.hs, cache.zs, cache.ss, cache.us, cache.params, cache.acts
    L = len(zs)
    grads = {k: np.zeros_like(p) for k, p in params.items()}
    zbar, du = [None] * L, dg
    for l in range(L):
        sbar = du @ params[f"W{l}"]
        grads[f"W{l}"] += du.T @ ss[l]
        zbar[l] = sbar * us[l + 1] * acts[l].d2f(zs[l])
        du = sbar * acts[l].df(zs[l])
    dh = np.zeros_like(zs[-1])
    for l in reversed(range(L)):
        dz = zbar[l] + dh * acts[l].df(zs[l])
        grads[f"W{l}"] += hs[l].T @ dz
        grads[f"b{l}"] += dz.sum(axis=0)
        dh = dz @ params[f"W{l}"].T
    return dh, grads
