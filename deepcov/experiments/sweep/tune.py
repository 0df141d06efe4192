"""Running a sweep's trials on Ray Tune (``deepcov sweep``).

Every trial is one Tune trial of the function trainable ``train_trial``, which runs
``deepcov.experiments.training.run_training`` — the function ``deepcov train`` runs — on the trial's
resolved config into ``DIR/trials/<name>`` and reports its result with ``tune.report``.
Tune's experiment state lives in ``DIR/tune``; ``Tuner.restore`` continues it (``--resume``):
finished and failed trials are kept, unfinished ones run again, and a trial whose run directory
already holds its run continues from that run's latest checkpoint.

Ray: without an address a local Ray instance is started on this machine (all its cores); with
one, the driver joins that cluster. Results come back to the driver through Ray; run directories
are written where the trial runs, so on a cluster DIR must be a path every node shares.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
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


def import_tune(address: str | None = None):
    """(ray, tune), or SweepError with the install command when Ray Tune is not installed."""
    ray_environment(address)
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
    """Tune function trainable: one trial's training run; reports the run's result once, at the end."""
    from ray import tune

    from deepcov.experiments.training import run_training  # the entry point of ``deepcov train``
    from deepcov.learners import validate_run_config
    from deepcov.runs.rundir import RunDir
    from deepcov.util.settings import read_mapping

    spec, sweep_dir = params["trial"], Path(params["sweep_dir"])
    config = validate_run_config(spec["config"], f"trial {spec['name']}")
    run = RunDir(sweep_dir / spec["run_dir"])
    resume = run.config_path.is_file()  # an interrupted trial, run again: continue its run
    if resume:
        stored = validate_run_config(read_mapping(run.config_path), str(run.config_path))
        if stored != config:
            raise SweepError(f"run directory {run.root} holds another run (its config.yaml differs)")
    result = run_training(config, run.root, resume=resume, time_limit_s=params.get("time_limit_s"))
    checkpoint = Path(result["checkpoint"])
    try:
        checkpoint = checkpoint.resolve().relative_to(sweep_dir.resolve())
    except ValueError:
        pass  # outside the sweep directory: keep it as it is
    tune.report({**result, "checkpoint": str(checkpoint)})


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


def start_ray(ray, address: str | None) -> bool:
    """Join the cluster at ``address`` or start a local instance; True when this call started Ray."""
    if address is not None:
        _check_reachable(address)
    if ray.is_initialized():
        return False  # a session the caller started (tests share one)
    options = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    if address is None:
        ray.init(address="local", num_cpus=os.cpu_count(), **options)  # a new instance, even beside `ray start`
        return True
    try:
        ray.init(address=address, **options)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise SweepError(
            f"--address {address}: cannot join the Ray cluster ({str(err).splitlines()[0]}; a cluster with token "
            "authentication needs its token in ~/.ray/auth_token or RAY_AUTH_TOKEN)"
        ) from None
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
def run_sweep(
    config_path: str | Path,
    trials: list[Trial],
    sweep_dir: str | Path,
    *,
    address: str | None = None,
    cpus_per_trial: float = 1,
    time_limit_s: float | None = None,
    resume: bool = False,
    progress: bool = True,
    callbacks: Sequence = (),
) -> tuple[dict, bool]:
    """Run (or with ``resume`` continue) the trials on Ray Tune; returns (summary, finished).

    finished is False when the sweep was interrupted (Ctrl-C) before every trial ended; the
    summary then holds the trials that ended, and ``resume=True`` continues the rest.
    callbacks: extra ``ray.tune.Callback`` objects (picklable: Tune stores them with the experiment, and
    a resumed sweep gets back the ones it started with).
    """
    ray, tune = import_tune(address)
    sweep_dir = Path(sweep_dir).resolve()
    tune_dir = sweep_dir / TUNE_DIR
    plan_path = sweep_dir / PLAN_FILE
    if resume:
        if not plan_path.is_file() or not tune_dir.is_dir():
            raise SweepError(f"--resume: {sweep_dir} holds no sweep to resume")
        check_same_plan(json.loads(plan_path.read_text()), trials, sweep_dir)
    elif plan_path.exists() or tune_dir.exists():
        raise SweepError(f"{sweep_dir} holds a sweep already (--resume continues it; or choose another --out)")
    if cpus_per_trial <= 0:
        raise SweepError(f"--cpus-per-trial {cpus_per_trial} must be positive")

    specs = [t.spec() for t in trials]
    started = start_ray(ray, address)
    try:
        if not resume:
            write_json(plan_path, plan_record(config_path, trials))
        recorder = SweepProgress(specs, sweep_dir, progress)
        trainable = tune.with_resources(train_trial, {"cpu": cpus_per_trial})
        run_config = tune.RunConfig(
            storage_path=str(sweep_dir),
            name=TUNE_DIR,
            verbose=0,
            callbacks=[recorder, *callbacks],
            failure_config=tune.FailureConfig(max_failures=0),
        )
        if resume:
            tuner = tune.Tuner.restore(
                str(tune_dir), trainable=trainable, resume_unfinished=True, resume_errored=False, restart_errored=False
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
                run_config=run_config,
            )
        # A failed trial's traceback goes to DIR/tune/<trial>/error.txt; its one-line error to the summary.
        tune_logger = logging.getLogger("ray.tune")
        level = tune_logger.level
        tune_logger.setLevel(logging.CRITICAL)
        try:
            results = tuner.fit()
        finally:
            tune_logger.setLevel(level)
        records = {}
        for result in results:
            if not result.config:
                continue  # never started (an interrupted sweep)
            spec = result.config["trial"]
            if result.error is not None:
                records[spec["name"]] = trial_record(spec, error=_error_line(result.error))
            elif result.metrics and "validation" in result.metrics:
                records[spec["name"]] = trial_record(spec, result.metrics)
    finally:
        if started:
            ray.shutdown()
    summary = build_summary(specs, records)
    write_json(sweep_dir / SUMMARY_FILE, summary)
    return summary, len(records) == len(specs)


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
            self.bar.set_postfix_str(f"running {len(self.running)}, failed {failed}")

    def on_trial_start(self, iteration, trials, trial, **info):
        self.running.add(_trial_name(trial))
        self._postfix()

    def _ended(self, trial, record):
        name = _trial_name(trial)
        self.running.discard(name)
        if name not in self.records and self.bar is not None:
            self.bar.update()
        self.records[name] = record
        self._postfix()
        write_json(self.sweep_dir / SUMMARY_FILE, build_summary(self.specs, self.records))

    def on_trial_complete(self, iteration, trials, trial, **info):
        if trial.last_result and "validation" in trial.last_result:
            self._ended(trial, trial_record(trial.config["trial"], trial.last_result))

    def on_trial_error(self, iteration, trials, trial, **info):
        error = trial.get_pickled_error() or trial.get_error() or "the trial failed"
        self._ended(trial, trial_record(trial.config["trial"], error=_error_line(error)))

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
