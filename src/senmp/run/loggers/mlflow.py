"""``--log mlflow:URI``: a run as an MLflow run (``mlflow-skinny``'s tracking client).

``URI`` is a tracking URI (``http://host:5000``, ``databricks``, ``sqlite:///mlflow.db`` with
the full ``mlflow`` package, or a folder, MLflow's file store, which MLflow 3 accepts only with
``MLFLOW_ALLOW_FILE_STORE=true``). The experiment is ``$MLFLOW_EXPERIMENT_NAME`` or ``senmp``.
Each senmp run is one MLflow run tagged ``senmp.run`` with its run directory's absolute path: a
resumed run finds it again, continues after its last step and ends it once more; parameters are
the configuration's attributes; at the end the summary's figures are metrics and tags, and
``config.xml``, ``summary.json`` and ``generations.csv`` artefacts, and the champion as a
controller file, ``champion-policy.json`` (``senmp.load_policy``; docs/policy.md).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from senmp._optional import require
from senmp.errors import RunError, SenmpError
from senmp.registry import failure
from senmp.run.loggers import Logger, run_identity

if TYPE_CHECKING:
    from senmp.run.loop import Run

TAG = "senmp.run"
"""The tag naming the senmp run (its directory's absolute path) an MLflow run records."""
STATUS = {"finished": "FINISHED", "interrupted": "KILLED", "failed": "FAILED"}
BATCH = 100  # MLflow's limit of parameters in one log_batch
CONTROLLER = "champion-policy.json"
"""The artefact holding the run's champion as a controller file (``senmp.load_policy``)."""


class MlflowLogger(Logger):
    """Scalars as metrics (step = generation), configuration as parameters, the summary and
    the run's files at its end."""

    kind = "mlflow"

    def __init__(self, target: str) -> None:
        super().__init__(target)
        require("mlflow", f"--log mlflow:{target}")
        from mlflow.entities import Metric, Param
        from mlflow.tracking import MlflowClient

        self._metric, self._param = Metric, Param
        self.client = MlflowClient(tracking_uri=target)
        self.run_id: str | None = None

    def _call(self, what: str, call: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return call(*args, **kwargs)
        except SenmpError:
            raise
        except Exception as exc:
            raise RunError(f"--log mlflow:{self.target}: {what} failed ({failure(exc)})"
                           ) from None

    def open(self, run: Run, name: str) -> int:
        c = self.client
        experiment = os.environ.get("MLFLOW_EXPERIMENT_NAME") or "senmp"
        found = self._call("finding the experiment", c.get_experiment_by_name, experiment)
        exp_id = (found.experiment_id if found is not None
                  else self._call("creating the experiment", c.create_experiment, experiment))
        identity = run_identity(run)
        quoted = identity.replace("\\", "\\\\").replace("'", "\\'")
        runs = self._call("finding the run", c.search_runs, [exp_id],
                          f"tags.`{TAG}` = '{quoted}'", max_results=1)
        if runs:
            self.run_id = runs[0].info.run_id
            self._call("continuing the run", c.update_run, self.run_id, status="RUNNING")
            history = self._call("reading the run's steps", c.get_metric_history,
                                 self.run_id, "evaluations")
            return max((m.step for m in history), default=0)
        created = self._call("creating the run", c.create_run, exp_id, run_name=name,
                             tags={TAG: identity, "senmp.seed": str(run.seed),
                                   "senmp.system": run.config.system.tag})
        self.run_id = created.info.run_id
        return 0

    def scalars(self, step: int, values: dict[str, float]) -> None:
        now = int(time.time() * 1000)
        metrics = [self._metric(k, float(v), now, step) for k, v in values.items()]
        self._call(f"logging generation {step}", self.client.log_batch, self.run_id,
                   metrics=metrics)

    def params(self, values: dict[str, str]) -> None:
        params = [self._param(k, v[:6000]) for k, v in values.items()]
        for i in range(0, len(params), BATCH):
            self._call("logging the configuration", self.client.log_batch, self.run_id,
                       params=params[i:i + BATCH])

    def summary(self, summary: dict[str, Any]) -> None:
        for key, value in summary.items():
            if isinstance(value, bool) or value is None or isinstance(value, str):
                self._call("tagging the summary", self.client.set_tag, self.run_id,
                           f"summary.{key}", str(value))
            elif isinstance(value, (int, float)):
                self._call("logging the summary", self.client.log_metric, self.run_id,
                           f"summary.{key}", float(value), step=self.last)

    def files(self, paths: list[Path]) -> None:
        for path in paths:
            self._call(f"storing {path.name}", self.client.log_artifact, self.run_id, str(path))
        if paths:
            self._controller(paths[0].parent)

    def _controller(self, run_dir: Path) -> None:
        """The run's champion as a controller file (``champion-policy.json``, docs/policy.md),
        or a tag saying why the run's system exports none."""
        from senmp.run.export import export

        with tempfile.TemporaryDirectory() as tmp:
            try:
                path, _ = export(run_dir, Path(tmp) / CONTROLLER)
            except SenmpError as exc:
                self._call("tagging the controller", self.client.set_tag, self.run_id,
                           "senmp.controller", f"not exported: {exc}"[:5000])
                return
            self._call(f"storing {CONTROLLER}", self.client.log_artifact, self.run_id,
                       str(path))

    def close(self, status: str) -> None:
        if self.run_id is not None:
            self._call("ending the run", self.client.set_terminated, self.run_id, STATUS[status])
