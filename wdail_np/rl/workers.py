"""Rollout worker processes (``--workers W``): the run's ``num_envs`` streams (``rollout.Streams``)
stepped by W processes at once, each process stepping a contiguous block of the streams.

Execution only: a stream's env, its seed and its action noise are those of ``rollout.Streams``
(``stream_seeds`` of the run's seed and the stream's index), and a worker steps it with the same
``Runner.collect``, so for a given ``num_envs`` every number of workers gives the same rollout, to
the bit, on the same machine.

Why whole rollouts: a MuJoCo step takes ~0.2 ms, and a message between processes costs about
as much, so a vector env that sends one message per step per env (gymnasium's
``AsyncVectorEnv``) is slower than one env. Here a worker gets one message per rollout (the
policy's parameters and the observation statistics) and runs its streams; the transitions come
back through one block of shared memory (``multiprocessing.shared_memory``), and only the
finished episodes' returns and lengths go through the pipe. Checkpoints hold every stream's
``Runner`` state under ``runner/streams/<i>/``, as ``rollout.Streams`` writes them.

A script of one's own that trains with workers needs the ``if __name__ == "__main__":`` guard of
every multiprocessing program with 'spawn' (each worker imports the script that started it);
the command line and notebooks need nothing.

Processes are started with 'spawn' (MuJoCo and EGL contexts do not survive ``fork``); each worker
makes its envs itself and ignores SIGINT and SIGTERM, so Ctrl-C (sent to the whole process group)
is the main process's to handle: it finishes the iteration with the workers and saves a
checkpoint. A worker that dies or fails raises ``WorkerError`` in the main process at once (the
training loop adds the last checkpoint and the resume command); the workers are closed on every
exit path (``close``, also at interpreter exit), and a worker whose main process is gone finds
its pipe closed and exits.
"""
from __future__ import annotations

import multiprocessing as mp
import signal
import weakref
from multiprocessing import shared_memory
from multiprocessing.connection import wait

import numpy as np

from ..io.limits import MAX_WORKERS
from .policy import GaussianPolicy
from .rollout import check_stream_state, make_runners, normalized, Rollout, STEP_FIELDS, stream_lengths, Streams

START_METHOD = "spawn"


class WorkerError(RuntimeError):
    """A rollout worker died or failed; the run cannot go on (its stream's state is lost)."""


def worker_blocks(num_envs: int, workers: int) -> list[list[int]]:
    """The stream indices each of ``workers`` processes steps: contiguous blocks, as equal as can be."""
    if not 1 <= workers <= min(num_envs, MAX_WORKERS):
        raise ValueError(f"--workers must be from 1 to num_envs = {num_envs} (each worker steps whole streams); "
                         f"got {workers}")
    sizes = stream_lengths(num_envs, workers)
    starts = np.cumsum([0] + sizes[:-1]).tolist()
    return [list(range(s0, s0 + n)) for s0, n in zip(starts, sizes)]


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


def _worker_main(conn, env_id: str, fixed_horizon: bool, seed: int, streams: list[int], policy_spec: dict,
                 shm_name: str, T: int, offsets: list[int], lengths: list[int]) -> None:
    """A worker: make its streams' envs, then answer the main process's messages until 'close'
    (or until its pipe closes: the main process is gone)."""
    for s in (signal.SIGINT, signal.SIGTERM):  # the main process's to handle (it finishes the iteration with us)
        signal.signal(s, signal.SIG_IGN)
    shm = runners = None
    try:
        runners = make_runners(env_id, seed, streams, fixed_horizon)
        policy = GaussianPolicy(**policy_spec)
        shm = shared_memory.SharedMemory(name=shm_name)
        arrays = _layout(shm.buf, T, runners[0].obs_dim, runners[0].act_dim)
        conn.send(("ready", None))
        while True:
            what, payload = conn.recv()
            if what == "collect":
                params, norm = payload
                policy.params = params
                policy.obs_norm.load_state_dict(norm)
                episodes = []
                for runner, o, n in zip(runners, offsets, lengths):
                    ro = runner.collect(policy, n)
                    for name in STEP_FIELDS:
                        arrays[name][o:o + n] = getattr(ro, name)
                    episodes.append((ro.episode_returns, ro.episode_lengths))
                conn.send(("done", episodes))
            elif what == "state":
                out = {}
                for i, runner in zip(streams, runners):
                    out.update(runner.state_dict(prefix=f"streams/{i}/"))
                conn.send(("state", out))
            elif what == "load":
                for i, runner in zip(streams, runners):
                    runner.load_state_dict(payload, prefix=f"streams/{i}/")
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
        for runner in runners or []:
            runner.env.close()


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


class WorkerStreams:
    """``rollout.Streams``' interface (``collect``, ``state_dict``, ``load_state_dict``, ``close``)
    over ``workers`` processes, each stepping a block of the ``num_envs`` streams (``worker_blocks``)."""

    def __init__(self, env_id: str, num_envs: int, workers: int, seed: int, rollout_steps: int, policy,
                 fixed_horizon: bool = False):
        self.n = int(workers)
        self.T = int(rollout_steps)
        self.lengths = stream_lengths(self.T, int(num_envs))
        offsets = np.cumsum([0] + self.lengths[:-1]).tolist()
        self.blocks = worker_blocks(int(num_envs), self.n)
        self.num_envs = int(num_envs)
        self.obs_dim, self.act_dim = policy.obs_dim, policy.act_dim
        spec = {"obs_dim": policy.obs_dim, "act_dim": policy.act_dim, "hidden": policy.hidden,
                "activation": policy.net.activation, "obs_clip": policy.obs_norm.clip, "obs_eps": policy.obs_norm.eps}
        ctx = mp.get_context(START_METHOD)
        self._procs, self._conns = [], []
        self._shm = shared_memory.SharedMemory(create=True, size=_nbytes(self.T, self.obs_dim, self.act_dim))
        self._arrays = _layout(self._shm.buf, self.T, self.obs_dim, self.act_dim)
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns, self._shm)
        try:
            for w, block in enumerate(self.blocks):
                here, there = ctx.Pipe()
                p = ctx.Process(target=_worker_main, name=f"wdail_np rollout worker {w}", daemon=True,
                                args=(there, env_id, fixed_horizon, seed, block, spec, self._shm.name, self.T,
                                      [offsets[i] for i in block], [self.lengths[i] for i in block]))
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

    def collect(self, policy, T: int) -> Rollout:
        """T transitions from π, every stream at once (the same rollout as ``rollout.Streams``)."""
        if T != self.T:
            raise ValueError(f"these workers collect rollouts of {self.T} steps, not {T}")
        self._send([("collect", (dict(policy.params), policy.obs_norm.state_dict()))] * self.n, "collecting a rollout")
        episodes = [e for done in self._gather("done", "collecting a rollout") for e in done]  # in stream order
        a = {name: self._arrays[name].copy() for name in STEP_FIELDS}
        ro = Rollout(**a, episode_returns=[r for rets, _ in episodes for r in rets],
                     episode_lengths=[n for _, lens in episodes for n in lens])
        return normalized(ro, policy)

    # -- checkpoint --------------------------------------------------------------------------
    def state_dict(self, prefix: str = "runner/") -> dict[str, np.ndarray]:
        """Every stream's ``Runner.state_dict``, under ``<prefix>streams/<i>/``."""
        self._send([("state", None)] * self.n, "saving its state")
        out = {}
        for st in self._gather("state", "saving its state"):
            out.update({f"{prefix}{k}": v for k, v in st.items()})
        return out

    def load_state_dict(self, state: dict, prefix: str = "runner/") -> None:
        for i in range(self.num_envs + 1):
            check_stream_state(state, f"{prefix}streams/{i}/", i if i < self.num_envs else None, self.num_envs)
        sub = {k[len(prefix):]: v for k, v in state.items() if k.startswith(f"{prefix}streams/")}
        self._send([("load", sub)] * self.n, "loading its state")
        try:
            self._gather("loaded", "loading its state")
        except WorkerError as e:
            raise ValueError(str(e)) from None

    def close(self) -> None:
        """Stop the workers and free the shared memory (again: nothing happens)."""
        self._arrays = None
        self._finalizer()


def make_streams(env_id: str, num_envs: int, workers: int, seed: int, rollout_steps: int, policy,
                 fixed_horizon: bool = False, bounds_env=None):
    """The rollout collector of a run: ``rollout.Streams`` for one worker (no process), else
    ``WorkerStreams`` over ``workers`` processes; the same rollouts either way. ``bounds_env``
    becomes its ``env``: an env of the task, read for its spaces (the action bounds), never stepped."""
    if int(workers) == 1:
        streams = Streams(env_id, num_envs, seed, rollout_steps, fixed_horizon)
    else:
        streams = WorkerStreams(env_id, num_envs, workers, seed, rollout_steps, policy, fixed_horizon)
    streams.env = bounds_env
    return streams
