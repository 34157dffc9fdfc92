"""Whole-rollout worker processes (``--workers N``): one rollout of T steps as N streams of about
T/N steps, each stream an env of its own stepped by a process of its own with the current policy.

Why whole rollouts: a MuJoCo step takes ~0.2 ms, and a message between processes costs about
as much, so a vector env that sends one message per step per env (gymnasium's
``AsyncVectorEnv``) is slower than one env. Here a worker gets one message per rollout (the
policy's parameters and the observation statistics) and runs its whole stream with
``rollout.Runner.collect``, the loop of a one-env run; the transitions come back through one
block of shared memory (``multiprocessing.shared_memory``), and only the finished episodes'
returns and lengths go through the pipe.

What a run with N streams is:

- **streams**: stream i holds rows [o_i, o_i + T_i) of the rollout, T_i = T // N, one more for
  the first T mod N streams; the rollout is the streams concatenated in stream order (the
  observation statistics are updated over it in that order, as one batch);
- **stream ends**: the last step of every stream that did not terminate is marked ``truncated``
  (it ends that stream's part of the rollout: GAE bootstraps V(s') there and does not run on
  into the next stream's first step; the reward scaler's running return restarts there too);
- **seeds**: ``SeedSequence(seed).spawn(N)`` gives stream i its child, which seeds the stream's
  env (its first reset and its action space) and its own action-noise Generator; the run's
  Generator is not drawn from by the rollout. A run is the same for the same seed and N;
- **checkpoints**: every stream's ``Runner`` state (the observation and episode in progress,
  the simulator and env RNG states) and its noise Generator, under ``runner/streams/<i>/``,
  so a resumed run continues bit for bit.

``--workers 1`` uses no worker process at all: the run is the one-env ``Runner``.

A script of one's own that trains with workers needs the ``if __name__ == "__main__":`` guard of
every multiprocessing program with 'spawn' (each worker imports the script that started it);
the command line and notebooks need nothing.

Processes are started with 'spawn' (MuJoCo and EGL contexts do not survive ``fork``); each worker
makes its env itself and ignores SIGINT and SIGTERM, so Ctrl-C (sent to the whole process group)
is the main process's to handle: it finishes the iteration with the workers and saves a
checkpoint. A worker that dies or fails raises ``WorkerError`` in the
main process at once (``training.run_loop`` adds the last checkpoint and the resume command); the
workers are closed on every exit path (``close``, also at interpreter exit), and a worker whose
main process is gone finds its pipe closed and exits.
"""
from __future__ import annotations

import multiprocessing as mp
import signal
import weakref
from multiprocessing import shared_memory
from multiprocessing.connection import wait

import numpy as np

from .envs import make_env
from .files import rng_state, set_rng_state
from .limits import MAX_WORKERS
from .policy import GaussianPolicy
from .rollout import Rollout, Runner

START_METHOD = "spawn"
FIELDS = ("obs", "next_obs", "actions", "env_rewards", "terminated", "truncated")
"""The Rollout arrays a worker writes into shared memory."""


class WorkerError(RuntimeError):
    """A rollout worker died or failed; the run cannot go on (its stream's state is lost)."""


def stream_lengths(T: int, n: int) -> list[int]:
    """T_i of the n streams: T // n each, one more for the first T mod n."""
    if not 1 <= n <= min(T, MAX_WORKERS):
        raise ValueError(f"--workers must be from 1 to {min(T, MAX_WORKERS)} (at most one per rollout step); got {n}")
    return [T // n + (1 if i < T % n else 0) for i in range(n)]


def stream_seeds(seed: int, n: int) -> list[tuple[int, np.random.SeedSequence]]:
    """(env seed, noise SeedSequence) of each of the n streams, from ``SeedSequence(seed).spawn(n)``."""
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        env_ss, noise_ss = child.spawn(2)
        out.append((int(env_ss.generate_state(1)[0] % (2**31 - 1)), noise_ss))
    return out


def _fields(T: int, obs_dim: int, act_dim: int) -> tuple[list[tuple], int]:
    """((name, shape, dtype, offset) of each Rollout array in the shared block, with the shapes and
    dtypes of ``Runner.collect``'s, each 8-byte aligned; the block's size in bytes)."""
    specs = {"obs": ((T, obs_dim), np.float64), "next_obs": ((T, obs_dim), np.float64),
             "actions": ((T, act_dim), np.float64), "env_rewards": ((T,), np.float64),
             "terminated": ((T,), np.bool_), "truncated": ((T,), np.bool_)}
    out, offset = [], 0
    for name, (shape, dtype) in specs.items():
        out.append((name, shape, dtype, offset))
        offset += -(-int(np.prod(shape)) * np.dtype(dtype).itemsize // 8) * 8  # 8-byte aligned
    return out, offset


def _layout(buf, T: int, obs_dim: int, act_dim: int) -> dict[str, np.ndarray]:
    """The Rollout arrays as views into one buffer (``_fields``)."""
    return {name: np.ndarray(shape, dtype=dtype, buffer=buf, offset=offset)
            for name, shape, dtype, offset in _fields(T, obs_dim, act_dim)[0]}


def _nbytes(T: int, obs_dim: int, act_dim: int) -> int:
    return _fields(T, obs_dim, act_dim)[1]


def _worker_main(index: int, conn, env_id: str, fixed_horizon: bool, env_seed: int, noise_ss, policy_spec: dict,
                 shm_name: str, T: int, offset: int, length: int) -> None:
    """A worker: make the stream's env, then answer the main process's messages until 'close'
    (or until its pipe closes: the main process is gone)."""
    for s in (signal.SIGINT, signal.SIGTERM):  # the main process's to handle (it finishes the iteration with us)
        signal.signal(s, signal.SIG_IGN)
    shm = env = None
    try:
        env = make_env(env_id, seed=env_seed, fixed_horizon=fixed_horizon)
        runner = Runner(env)
        rng = np.random.default_rng(noise_ss)
        policy = GaussianPolicy(**policy_spec)
        shm = shared_memory.SharedMemory(name=shm_name)
        arrays = _layout(shm.buf, T, runner.obs_dim, runner.act_dim)
        rows = slice(offset, offset + length)
        conn.send(("ready", None))
        while True:
            what, payload = conn.recv()
            if what == "collect":
                params, norm = payload
                policy.params = params  # unpickled in their memory order (the one-row products' kernels)
                policy.obs_norm.load_state_dict(norm)
                ro = runner.collect(policy, length, rng)
                for name in FIELDS:
                    arrays[name][rows] = getattr(ro, name)
                conn.send(("done", (ro.episode_returns, ro.episode_lengths)))
            elif what == "state":
                conn.send(("state", {**runner.state_dict(prefix=""), "rng": rng_state(rng)}))
            elif what == "load":
                runner.load_state_dict(payload, prefix="")
                set_rng_state(rng, payload["rng"])
                conn.send(("loaded", None))
            elif what == "close":
                break
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass  # the main process is gone: nothing to report to
    except BaseException as e:  # noqa: BLE001 (reported to the main process, which raises it)
        try:
            conn.send(("error", (type(e).__name__, str(e))))
        except (OSError, ValueError):
            pass
    finally:
        arrays = None
        if shm is not None:
            shm.close()
        if env is not None:
            env.close()


def _shutdown(procs: list, conns: list, shm) -> None:
    """Stop every worker (asked first, killed after 5 s), free the shared memory."""
    for c in conns:
        try:
            c.send(("close", None))
        except (OSError, ValueError):
            pass
    for p in procs:
        p.join(timeout=5)
    for p in procs:
        if p.is_alive():  # it ignores SIGTERM: a worker that did not stop when asked is killed
            p.kill()
            p.join()
    for c in conns:
        c.close()
    if shm is not None:
        try:
            shm.close()
        except BufferError:  # views of it still exist (at interpreter exit): the unlink frees it
            pass
        try:
            shm.unlink()
        except FileNotFoundError:
            pass


class WorkerRunner:
    """``Runner``'s interface (``collect``, ``state_dict``, ``load_state_dict``, ``env``) over N
    worker processes, one stream each (see the module's docstring); ``close`` stops them. ``env``,
    if given, is the main process's env: read for its spaces (the action bounds), never stepped."""

    def __init__(self, env_id: str, workers: int, seed: int, rollout_steps: int, policy,
                 fixed_horizon: bool = False, env=None):
        self.env = env
        self.n = int(workers)
        self.T = int(rollout_steps)
        self.lengths = stream_lengths(self.T, self.n)
        self.offsets = np.cumsum([0] + self.lengths[:-1]).tolist()
        self.obs_dim, self.act_dim = policy.obs_dim, policy.act_dim
        spec = {"obs_dim": policy.obs_dim, "act_dim": policy.act_dim, "hidden": policy.hidden,
                "activation": policy.net.activation, "obs_clip": policy.obs_norm.clip}
        ctx = mp.get_context(START_METHOD)
        self._procs, self._conns = [], []
        self._shm = shared_memory.SharedMemory(create=True, size=_nbytes(self.T, self.obs_dim, self.act_dim))
        self._arrays = _layout(self._shm.buf, self.T, self.obs_dim, self.act_dim)
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns, self._shm)
        try:
            for i, (env_seed, noise_ss) in enumerate(stream_seeds(seed, self.n)):
                here, there = ctx.Pipe()
                p = ctx.Process(target=_worker_main, name=f"wdail_np rollout worker {i}", daemon=True,
                                args=(i, there, env_id, fixed_horizon, env_seed, noise_ss, spec, self._shm.name,
                                      self.T, self.offsets[i], self.lengths[i]))
                p.start()
                there.close()  # the worker holds the other end: its death closes the pipe
                self._procs.append(p)
                self._conns.append(here)
            self._gather("ready", "starting")
        except BaseException:
            self.close()
            raise

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    def _receive(self, i: int, doing: str):
        """The next message of worker i; WorkerError if it died or failed instead."""
        conn, p = self._conns[i], self._procs[i]
        while True:
            ready = wait([conn, p.sentinel])
            if conn in ready:
                try:
                    what, payload = conn.recv()
                except (EOFError, OSError):
                    ready = [p.sentinel]
                else:
                    if what == "error":
                        kind, message = payload
                        raise WorkerError(f"rollout worker {i} of {self.n} failed while {doing}: {kind}: {message}")
                    return what, payload
            if p.sentinel in ready:
                p.join(timeout=1)
                raise WorkerError(f"rollout worker {i} of {self.n} (pid {p.pid}) died while {doing} "
                                  f"(exit code {p.exitcode})")

    def _gather(self, expect: str, doing: str) -> list:
        out = []
        for i in range(self.n):
            what, payload = self._receive(i, doing)
            if what != expect:
                raise WorkerError(f"rollout worker {i} of {self.n} answered {what!r} while {doing}, not {expect!r}")
            out.append(payload)
        return out

    def _send(self, messages, doing: str) -> None:
        for i, msg in enumerate(messages):
            try:
                self._conns[i].send(msg)
            except (OSError, ValueError):
                self._receive(i, doing)  # raises: it died or failed
                raise

    def collect(self, policy, T: int, rng: np.random.Generator | None = None) -> Rollout:
        """T transitions from π, every stream at once; ``rng`` is not drawn from (each stream has
        its own Generator). The normaliser is not updated here (the caller does it after)."""
        if T != self.T:
            raise ValueError(f"these workers collect rollouts of {self.T} steps, not {T}")
        payload = (dict(policy.params), policy.obs_norm.state_dict())
        self._send([("collect", payload)] * self.n, "collecting a rollout")
        done = self._gather("done", "collecting a rollout")
        a = {name: self._arrays[name].copy() for name in FIELDS}
        ends = np.array(self.offsets) + np.array(self.lengths) - 1
        a["truncated"][ends] |= ~a["terminated"][ends]  # a stream's end is the end of its rollout
        ro = Rollout(a["obs"], a["next_obs"], a["actions"], a["env_rewards"], a["terminated"], a["truncated"],
                     episode_returns=[r for rets, _ in done for r in rets],
                     episode_lengths=[n for _, lens in done for n in lens])
        ro.obs_n = policy.obs_norm(ro.obs)
        ro.next_obs_n = policy.obs_norm(ro.next_obs)
        return ro

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self, prefix: str = "runner/") -> dict[str, np.ndarray]:
        """Every stream's ``Runner.state_dict`` and noise Generator, under ``<prefix>streams/<i>/``."""
        self._send([("state", None)] * self.n, "saving its state")
        out = {}
        for i, st in enumerate(self._gather("state", "saving its state")):
            out.update({f"{prefix}streams/{i}/{k}": v for k, v in st.items()})
        return out

    def load_state_dict(self, state: dict, prefix: str = "runner/") -> None:
        subs = []
        for i in range(self.n):
            p = f"{prefix}streams/{i}/"
            sub = {k[len(p):]: v for k, v in state.items() if k.startswith(p)}
            if not sub:
                raise ValueError(f"the checkpoint holds no state of rollout stream {i} ({p}...): it was written by a "
                                 f"run with another number of workers than {self.n}")
            subs.append(sub)
        self._send([("load", s) for s in subs], "loading its state")
        try:
            self._gather("loaded", "loading its state")
        except WorkerError as e:
            raise ValueError(str(e)) from None

    def close(self) -> None:
        """Stop the workers and free the shared memory (again: nothing happens)."""
        self._arrays = None
        self._finalizer()


def make_runner(env, workers: int, env_id: str, seed: int, rollout_steps: int, policy, fixed_horizon: bool = False):
    """The rollout collector of a run: ``Runner(env)`` for one worker (no process), else a
    ``WorkerRunner`` over ``workers`` processes (``env`` is then not stepped)."""
    if int(workers) == 1:
        return Runner(env)
    return WorkerRunner(env_id, workers, seed, rollout_steps, policy, fixed_horizon, env=env)
