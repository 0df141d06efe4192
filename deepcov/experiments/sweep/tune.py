"""Running a sweep's trials on Ray Tune (``deepcov sweep``).

Every trial is one Tune trial of the function trainable ``train_trial``, which runs
``deepcov.experiments.training.run_training`` — the function ``deepcov train`` runs — on the trial's
resolved config into ``DIR/trials/<name>``. Every periodic checkpoint the learner writes (every
``checkpoint_every`` episodes of the tabular learner, ``checkpoint_every_frames`` frames of the DQN) is
reported to Tune as a Tune checkpoint (the checkpoint file and ``config.yaml``), and the end of the run
as its result with the run directory (periodic checkpoints aside) as the trial's last checkpoint.

Failures: a trial whose worker or node is lost is restarted by Tune up to ``max_failures`` times
(``FailureConfig``), from its last Tune checkpoint (``tune.get_checkpoint()``): the run directory
continues exactly as ``deepcov train --resume`` continues it, so the finished run is the one an
uninterrupted trial makes, apart from its TensorBoard log. Tune's experiment state lives in
``DIR/tune`` (or ``--storage``); ``Tuner.restore`` continues it (``--resume``, also after the driver
was killed): finished and failed trials are kept, unfinished ones continue from their checkpoints.

Ray: without an address a local Ray instance is started on this machine (all its cores); with
one, the driver joins that cluster with the cluster's own authentication mode
(``match_authentication``). Results come back to the driver through Ray; run directories are written
where the trial runs: on a cluster, DIR is a path every node shares, or ``--storage`` names storage
that every node reaches (the trials' checkpoints go there, and the driver copies each finished run
directory from there into DIR at the end).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import socket
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from deepcov.experiments.sweep.plan import (
    PLAN_FILE,
    SUMMARY_FILE,
    TUNE_DIR,
    SweepError,
    Trial,
    build_summary,
    check_same_plan,
    plan_record,
    ray_environment,
    trial_record,
    write_json,
)

try:
    from ray.tune import Callback as _Callback
except ImportError:  # Ray is optional: import_tune() says how to install it
    _Callback = object

INSTALL_HINT = 'deepcov sweep needs Ray Tune, rliable and pandas<3: pip install "deepcov[sweep]"'
CONNECT_TIMEOUT_S = 5.0
MAX_FAILURES = 3  # restarts of a trial after a lost node or worker (--max-failures)
START_ATTEMPTS = 3  # tries at starting a local Ray instance (start_local_ray)
FINAL_SKIP = ("checkpoints", ".lock")  # what a run directory's final Tune checkpoint leaves out


def import_tune():
    """(ray, tune), or SweepError with the install command when Ray Tune is not installed."""
    ray_environment()
    try:
        import ray
        from ray import tune
    except ImportError:
        raise SweepError(INSTALL_HINT) from None
    try:
        import rliable.library  # noqa: F401  (the summary's statistics; fails under pandas 3)
    except ImportError:
        raise SweepError(INSTALL_HINT) from None
    return ray, tune


# ------------------------------------------------------------------------------ the trainable
def train_trial(params: dict) -> None:
    """Tune function trainable: one trial's training run.

    Reports each periodic checkpoint to Tune as it is written, and the run's result at the end with the
    run directory as the last checkpoint. Restarted after a failure (or in a resumed sweep), it continues
    from the run directory's latest checkpoint, which it first takes from the trial's last Tune checkpoint
    where the run directory lacks it (a node that does not share the disk of the one that failed).
    A ValueError of the trial's own (a config or run directory that cannot take the run) is reported as the
    trial's ``error`` and not restarted; anything else (a lost worker or node, another exception) fails the
    attempt, and Tune restarts it up to ``max_failures`` times.
    """
    import ray
    from ray import tune

    from deepcov.runs.rundir import RunDirBusy

    node_id = ray.get_runtime_context().get_node_id()
    try:
        _train_trial(params, node_id)
    except RunDirBusy:
        raise  # the process of a lost attempt still holds the run directory: worth a restart
    except ValueError as err:  # the trial's own fault (its config, its run directory): a restart ends alike
        tune.report({"error": _error_line(err), "node_id": node_id})


def _train_trial(params: dict, node_id: str) -> None:
    from ray import tune

    from deepcov.experiments.training import run_training  # the entry point of ``deepcov train``
    from deepcov.learners import validate_run_config
    from deepcov.runs.rundir import RunDir
    from deepcov.util.settings import read_mapping

    spec, sweep_dir = params["trial"], Path(params["sweep_dir"])
    config = validate_run_config(spec["config"], f"trial {spec['name']}")
    run = RunDir(sweep_dir / spec["run_dir"])
    restored = tune.get_checkpoint()
    if restored is not None:
        with restored.as_directory() as folder:
            _restore_run_dir(Path(folder), run)
    resume = run.config_path.is_file()  # an interrupted or restarted trial: continue its run
    if resume:
        stored = validate_run_config(read_mapping(run.config_path), str(run.config_path))
        if stored != config:
            raise SweepError(f"run directory {run.root} holds another run (its config.yaml differs)")

    def report_checkpoint(path: Path, step: int) -> None:
        with tempfile.TemporaryDirectory(prefix="deepcov-trial-") as folder:
            (Path(folder) / "checkpoints").mkdir()
            shutil.copy2(run.config_path, Path(folder) / run.config_path.name)
            shutil.copy2(path, Path(folder) / "checkpoints" / path.name)
            tune.report({"step": step, "node_id": node_id}, checkpoint=tune.Checkpoint.from_directory(folder))

    result = run_training(
        config, run.root, resume=resume, time_limit_s=params.get("time_limit_s"), on_checkpoint=report_checkpoint
    )
    checkpoint = Path(result["checkpoint"])
    try:
        checkpoint = checkpoint.resolve().relative_to(sweep_dir.resolve())
    except ValueError:
        pass  # outside the sweep directory: keep it as it is
    with tempfile.TemporaryDirectory(prefix="deepcov-trial-") as folder:
        shutil.copytree(run.root, folder, dirs_exist_ok=True, ignore=lambda d, names: FINAL_SKIP)
        tune.report(
            {**result, "checkpoint": str(checkpoint), "node_id": node_id},
            checkpoint=tune.Checkpoint.from_directory(folder),
        )


def _restore_run_dir(folder: Path, run) -> None:
    """Put a Tune checkpoint's files (config.yaml, checkpoints/step_N.pt or a whole finished run) into the run
    directory where it lacks them; files already there (a shared disk) are kept."""
    for path in sorted(folder.rglob("*")):
        target = run.root / path.relative_to(folder)
        if path.is_file() and not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)


# ------------------------------------------------------------------------------ Ray
def _check_reachable(address: str) -> None:
    """SweepError (one line) unless something listens at ``host:port`` within CONNECT_TIMEOUT_S.

    Ray's own connection attempt retries for about a minute before it gives up.
    """
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise SweepError(f"--address {address!r} is not HOST:PORT (e.g. 10.0.0.1:6379) or 'auto'")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise SweepError(f"--address {address}: no Ray cluster answers there ({err.strerror or err})") from None


AUTH_HOW = (
    "set RAY_AUTH_MODE=token and the cluster's token (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token) "
    "for a cluster started with token authentication, RAY_AUTH_MODE=disabled (or nothing) for one without"
)


def _token_available() -> bool:
    """Whether this machine holds a Ray token (where Ray looks for one: the variable, the path, the file)."""
    if os.environ.get("RAY_AUTH_TOKEN"):
        return True
    return Path(os.environ.get("RAY_AUTH_TOKEN_PATH") or Path.home() / ".ray" / "auth_token").is_file()


@contextlib.contextmanager
def _quiet_stderr():
    """Ray's C++ client logs a failed authentication to file descriptor 2: keep it off the terminal."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _set_auth_mode(mode: str | None) -> None:
    """RAY_AUTH_MODE for this process (None: unset), and Ray's cached config and token refreshed to it."""
    from ray._raylet import AuthenticationTokenLoader, Config

    if mode is None:
        os.environ.pop("RAY_AUTH_MODE", None)
    else:
        os.environ["RAY_AUTH_MODE"] = mode
    Config.initialize("")  # Ray reads the mode once; as ray.init does when it turns token mode on
    AuthenticationTokenLoader.instance().reset_cache()


def cluster_uses_tokens(gcs_address: str) -> bool | None:
    """Ask the cluster at ``gcs_address`` (``host:port``) whether it uses token authentication.

    A client without a token is refused by a cluster with token authentication and answered by one without;
    a client with a token is answered by both, so the question is asked without one. None where the
    cluster did not answer at all (ray.init then says why).
    """
    from ray._raylet import GcsClient
    from ray.exceptions import AuthenticationError

    before = os.environ.get("RAY_AUTH_MODE")
    _set_auth_mode("disabled")
    try:
        with _quiet_stderr():
            GcsClient(address=gcs_address).get_all_node_info(timeout=CONNECT_TIMEOUT_S)
        return False
    except AuthenticationError:
        return True
    except Exception:  # noqa: BLE001  (no answer, or an answer of another kind: leave it to ray.init)
        return None
    finally:
        _set_auth_mode(before)


def match_authentication(address: str) -> None:
    """Set this driver's authentication mode to the cluster's at ``address``; SweepError (one line) where
    the mode set here (RAY_AUTH_MODE) differs from the cluster's, or the cluster needs a token and none is here.

    A token in ``~/.ray/auth_token`` alone does not turn token mode on (an earlier local ``ray.init`` or
    ``ray start`` leaves one behind): the cluster says which mode it uses.
    """
    from ray._private.services import canonicalize_bootstrap_address

    if address.startswith("ray://"):
        return  # Ray Client: its own connection, its own errors
    gcs = canonicalize_bootstrap_address(address)
    tokens = None if gcs is None else cluster_uses_tokens(gcs)
    if tokens is None:
        return
    mode = (os.environ.get("RAY_AUTH_MODE") or "").lower() or None
    if tokens and mode == "disabled":
        raise SweepError(
            f"--address {address}: the cluster uses token authentication but RAY_AUTH_MODE=disabled here; {AUTH_HOW}"
        )
    if not tokens and mode == "token":
        raise SweepError(
            f"--address {address}: the cluster uses no token authentication but RAY_AUTH_MODE=token here; {AUTH_HOW}"
        )
    if tokens and not _token_available():
        raise SweepError(f"--address {address}: the cluster uses token authentication and no token is here; {AUTH_HOW}")
    _set_auth_mode("token" if tokens else "disabled")


def _ray_processes() -> set[int]:
    """The process ids of this process's descendants that run Ray's own programs (empty without psutil)."""
    try:
        import psutil
    except ImportError:
        return set()
    import ray

    home = str(Path(ray.__file__).parent)
    found = set()
    for child in psutil.Process().children(recursive=True):
        with contextlib.suppress(psutil.Error):
            if any(home in part for part in child.cmdline()[:3]):
                found.add(child.pid)
    return found


def _stop_processes(pids: set[int]) -> None:
    """Kill the processes ``pids`` (those a failed start left behind) and wait for them."""
    if not pids:
        return
    import psutil

    procs = []
    for pid in pids:
        with contextlib.suppress(psutil.Error):
            proc = psutil.Process(pid)
            proc.kill()
            procs.append(proc)
    psutil.wait_procs(procs, timeout=10)


def retry_ray_start(start, attempts: int = START_ATTEMPTS, what: str = "Ray"):
    """``start()`` (a Ray start-up: ``ray.init``, a ``ray.cluster_utils.Cluster``), tried up to ``attempts`` times.

    On a machine whose cores are busy, Ray 2.60's start-up misses one of its fixed deadlines now and then: the
    raylet gives the dashboard agent 15 s to write its port files and aborts after that, and the driver gives
    the raylet 30 s to register; neither is a setting (``RAY_raylet_start_wait_time_s`` and
    ``RAY_agent_register_timeout_ms`` change neither). A failed try's processes are stopped (a failed
    ``ray.init`` leaves them running, out of ``ray.shutdown``'s reach) and the next try finds Ray's files in
    the page cache. Returns what ``start`` returns; SweepError (one line) after the last try. The workers it
    starts run at the driver's priority (``RAY_worker_niceness=0`` unless set).
    """
    # Trials at the driver's priority, as Ray's own job manager runs them: Ray's default worker niceness (15)
    # starves them beside any busy process (seen: sweep trials at 5 % of a core beside two CPU-bound jobs, a
    # test suite stalled). Set RAY_worker_niceness yourself to keep Ray's default.
    os.environ.setdefault("RAY_worker_niceness", "0")
    for attempt in range(1, attempts + 1):
        before = _ray_processes()
        try:
            return start()
        except Exception as err:  # noqa: BLE001  (Ray raises plain Exception on a start-up timeout)
            with contextlib.suppress(Exception):
                import ray

                ray.shutdown()
            _stop_processes(_ray_processes() - before)
            if attempt == attempts:
                lines = [line for line in str(err).splitlines() if line.strip()]
                first = lines[0].strip() if lines else type(err).__name__
                raise SweepError(f"{what} did not start on this machine ({attempts} tries): {first}") from None


def start_local_ray(ray, **options) -> None:
    """Start a new local Ray instance (``ray.init(address="local", ...)``), with retries (``retry_ray_start``)."""
    retry_ray_start(lambda: ray.init(address="local", **options), what="a local Ray instance")


def start_ray(ray, address: str | None) -> bool:
    """Join the cluster at ``address`` or start a local instance; True when this call started Ray."""
    if address is not None:
        _check_reachable(address)
    if ray.is_initialized():
        return False  # a session the caller started (tests share one)
    options = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    if address is None:
        start_local_ray(ray, num_cpus=os.cpu_count(), **options)  # a new instance, even beside `ray start`
        return True
    from ray.exceptions import AuthenticationError

    match_authentication(address)
    try:
        ray.init(address=address, **options)
    except (ConnectionError, RuntimeError, ValueError, AuthenticationError) as err:
        first = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise SweepError(f"--address {address}: cannot join the Ray cluster ({first}; {AUTH_HOW})") from None
    return True


def _error_line(error) -> str:
    """One line naming a failed trial's original exception.

    error: the exception Tune gives back (a RayTaskError whose ``cause`` is the trainable's own
    exception) or the text of the traceback (when the exception could not be pickled).
    """
    if isinstance(error, BaseException):
        cause = getattr(error, "cause", None) or error
        lines = [line for line in str(cause).splitlines() if line.strip()]
        return f"{type(cause).__name__}: {lines[0].strip() if lines else ''}".rstrip(": ")
    lines = [line for line in str(error).splitlines() if line.strip()]
    return lines[-1].strip() if lines else "the trial failed"


# ------------------------------------------------------------------------------ the sweep
def experiment_path(sweep_dir: Path, storage: str | None) -> str:
    """Where Tune keeps the sweep's experiment state: ``DIR/tune``, or ``STORAGE/<DIR's name>``."""
    if storage is None:
        return str(sweep_dir / TUNE_DIR)
    return f"{storage.rstrip('/')}/{sweep_dir.name}"


def run_sweep(
    config_path: str | Path,
    trials: list[Trial],
    sweep_dir: str | Path,
    *,
    address: str | None = None,
    cpus_per_trial: float = 1,
    time_limit_s: float | None = None,
    resume: bool = False,
    max_failures: int = MAX_FAILURES,
    storage: str | None = None,
    progress: bool = True,
    callbacks: Sequence = (),
) -> tuple[dict, bool]:
    """Run (or with ``resume`` continue) the trials on Ray Tune; returns (summary, finished).

    finished is False when the sweep was interrupted (Ctrl-C) before every trial ended; the
    summary then holds the trials that ended, and ``resume=True`` continues the rest.
    max_failures: how often Tune restarts a trial after a failure (a lost node or worker, an error in
    training) before it counts as failed; storage: a URI (a shared path, ``s3://...``: any filesystem
    pyarrow takes) for Tune's experiment state and the trials' checkpoints, for clusters whose nodes share
    no disk (None: ``DIR/tune``). A resumed sweep keeps the storage it started with.
    callbacks: extra ``ray.tune.Callback`` objects (picklable: Tune stores them with the experiment, and
    a resumed sweep gets back the ones it started with).
    """
    ray, tune = import_tune()
    sweep_dir = Path(sweep_dir).resolve()
    plan_path = sweep_dir / PLAN_FILE
    if cpus_per_trial <= 0:
        raise SweepError(f"--cpus-per-trial {cpus_per_trial} must be positive")
    if max_failures < 0:
        raise SweepError(f"--max-failures {max_failures} must be at least 0")
    if resume:
        if not plan_path.is_file():
            raise SweepError(f"--resume: {sweep_dir} holds no sweep to resume")
        stored = json.loads(plan_path.read_text())
        check_same_plan(stored, trials, sweep_dir)
        if storage is not None and storage != stored.get("storage"):
            raise SweepError(f"--resume: {sweep_dir} was started with --storage {stored.get('storage')}, not {storage}")
        storage = stored.get("storage")
    elif plan_path.exists() or (sweep_dir / TUNE_DIR).exists():
        raise SweepError(f"{sweep_dir} holds a sweep already (--resume continues it; or choose another --out)")
    path = experiment_path(sweep_dir, storage)

    specs = [t.spec() for t in trials]
    started = start_ray(ray, address)
    try:
        if resume and not tune.Tuner.can_restore(path):
            raise SweepError(f"--resume: {sweep_dir} holds no sweep to resume (no Tune experiment at {path})")
        if not resume:
            write_json(plan_path, plan_record(config_path, trials, storage))
        recorder = SweepProgress(specs, sweep_dir, progress)
        trainable = tune.with_resources(train_trial, {"cpu": cpus_per_trial})
        if resume:
            tuner = tune.Tuner.restore(
                path, trainable=trainable, resume_unfinished=True, resume_errored=False, restart_errored=False
            )
        else:
            params = {
                "trial": tune.grid_search(specs),
                "sweep_dir": str(sweep_dir),
                "time_limit_s": time_limit_s,
            }
            tuner = tune.Tuner(
                trainable,
                param_space=params,
                tune_config=tune.TuneConfig(
                    trial_name_creator=_trial_name,
                    trial_dirname_creator=_trial_name,
                    reuse_actors=True,  # one worker process runs trial after trial: torch is imported once
                ),
                run_config=tune.RunConfig(
                    storage_path=str(sweep_dir) if storage is None else storage,
                    name=TUNE_DIR if storage is None else sweep_dir.name,
                    verbose=0,
                    callbacks=[recorder, *callbacks],
                    failure_config=tune.FailureConfig(max_failures=max_failures),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=1),  # the latest: where a restart continues
                ),
            )
        # A failed trial's traceback goes to DIR/tune/<trial>/error.txt; its one-line error to the summary.
        tune_logger = logging.getLogger("ray.tune")
        level = tune_logger.level
        tune_logger.setLevel(logging.CRITICAL)
        try:
            results = tuner.fit()
        finally:
            tune_logger.setLevel(level)
        # The callback that ran (a resumed sweep's is Tune's stored copy) wrote every trial that ended.
        records = _previous_records(sweep_dir, specs)
        for result in results:
            name = result.config["trial"]["name"] if result.config else Path(result.path).name
            spec = next((s for s in specs if s["name"] == name), None)
            if spec is None or name in records:
                continue
            if result.error is not None:  # e.g. a trial cancelled before it started: Tune gives no config
                records[name] = trial_record(spec, error=_error_line(result.error))
            elif result.metrics and "error" in result.metrics:
                records[name] = trial_record(spec, error=result.metrics["error"], node_id=result.metrics.get("node_id"))
            elif result.metrics and "validation" in result.metrics:
                records[name] = _finished_record(spec, result.metrics, 0)
        if storage is not None:
            _fetch_run_dirs(results, sweep_dir, specs)
    finally:
        if started:
            ray.shutdown()
    summary = build_summary(specs, records)
    write_json(sweep_dir / SUMMARY_FILE, summary)
    return summary, len(records) == len(specs)


def _finished_record(spec: dict, metrics: dict, retries: int) -> dict:
    return trial_record(
        spec, metrics, node_id=metrics.get("node_id"), retries=retries, wall_s=metrics.get("time_total_s")
    )


def _fetch_run_dirs(results, sweep_dir: Path, specs: list[dict]) -> None:
    """With ``--storage``: every finished trial's run directory (its last Tune checkpoint) into DIR/trials,
    where the trial ran on a node whose disk the driver does not share."""
    by_name = {s["name"]: s for s in specs}
    for result in results:
        if not result.config or result.error is not None or result.checkpoint is None or "error" in result.metrics:
            continue
        spec = by_name.get(result.config["trial"]["name"])
        root = sweep_dir / spec["run_dir"] if spec else None
        if root is None or (root / "checkpoint.pt").is_file():
            continue
        with result.checkpoint.as_directory() as folder:
            shutil.copytree(folder, root, dirs_exist_ok=True)


def _trial_name(trial) -> str:
    return trial.config["trial"]["name"]


class SweepProgress(_Callback):
    """Tune callback: a progress bar of trials, and summary.json rewritten whenever a trial ends.

    Tune pickles its callbacks into the experiment state and a restored sweep gets them back from
    there: only the plan is pickled, and the records start again from summary.json.
    """

    def __init__(self, specs: list[dict], sweep_dir: Path, progress: bool = True):
        self.specs, self.sweep_dir, self.progress = specs, sweep_dir, progress
        self.records = _previous_records(sweep_dir, specs)
        self.running: set[str] = set()
        self.bar = None

    def __getstate__(self):
        return {"specs": self.specs, "sweep_dir": self.sweep_dir, "progress": self.progress}

    def __setstate__(self, state):
        self.__init__(**state)

    def setup(self, **info):
        from tqdm import tqdm

        self.records = _previous_records(self.sweep_dir, self.specs)  # a resumed sweep: what the last run wrote
        self.bar = tqdm(
            total=len(self.specs),
            initial=len(self.records),
            desc="sweep",
            unit="trial",
            disable=not self.progress,
            file=sys.stderr,
        )
        self._postfix()

    def _postfix(self):
        if self.bar is not None:
            failed = sum("error" in r for r in self.records.values())
            retried = sum(bool(r.get("retries")) for r in self.records.values())
            self.bar.set_postfix_str(f"running {len(self.running)}, failed {failed}, retried {retried}")

    def on_trial_start(self, iteration, trials, trial, **info):
        self.running.add(_trial_name(trial))
        self._postfix()

    def on_trial_recover(self, iteration, trials, trial, **info):
        self.running.discard(_trial_name(trial))  # Tune starts it again (on_trial_start)
        self._postfix()

    def _ended(self, trial, record):
        name = _trial_name(trial)
        self.running.discard(name)
        earlier = self.records.get(name)
        if earlier is not None and "error" not in earlier:
            return  # finished in an earlier run of a resumed sweep: Tune reports it again, its record stands
        if earlier is None and self.bar is not None:
            self.bar.update()
        self.records[name] = record
        self._postfix()
        write_json(self.sweep_dir / SUMMARY_FILE, build_summary(self.specs, self.records))

    def on_trial_complete(self, iteration, trials, trial, **info):
        if trial.last_result and "error" in trial.last_result:  # the trial's own error, reported (train_trial)
            record = trial_record(
                trial.config["trial"],
                error=trial.last_result["error"],
                node_id=trial.last_result.get("node_id"),
                retries=trial.num_failures,
            )
            self._ended(trial, record)
        elif trial.last_result and "validation" in trial.last_result:
            self._ended(trial, _finished_record(trial.config["trial"], trial.last_result, trial.num_failures))

    def on_trial_error(self, iteration, trials, trial, **info):
        error = trial.get_pickled_error() or trial.get_error() or "the trial failed"
        retries = max(trial.num_failures - 1, 0)  # the last failure is the one that ended it
        node = (trial.last_result or {}).get("node_id")
        self._ended(trial, trial_record(trial.config["trial"], error=_error_line(error), node_id=node, retries=retries))

    def on_experiment_end(self, trials, **info):
        if self.bar is not None:
            self.bar.close()


def _previous_records(sweep_dir: Path, specs: list[dict]) -> dict[str, dict]:
    """The trials an earlier (interrupted) run of this sweep recorded in summary.json."""
    path = sweep_dir / SUMMARY_FILE
    if not path.is_file():
        return {}
    names = {s["name"] for s in specs}
    try:
        return {t["name"]: t for t in json.loads(path.read_text())["trials"] if t["name"] in names}
    except (ValueError, KeyError, TypeError):
        return {}
