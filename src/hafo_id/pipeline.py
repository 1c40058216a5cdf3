"""Glue between the Snakemake workflow and the package: discovery and job wrapping.

The ``.smk`` files stay thin: they call ``Discovery`` for the DAG and
``run_logged`` in every script, which sends the job's log to its ``log:`` file and
turns the package's user-facing errors (bad data, a stage the data cannot
support) into a clear message and a failed job, leaving nothing half-written.
"""

from __future__ import annotations

import contextlib
import logging
import re
import sys
import traceback
from pathlib import Path

from hafo_id.io.validate import dataset_kinds, discover
from hafo_id.io.yamlio import YamlError, load_yaml

log = logging.getLogger("hafo_id")


class Discovery:
    """The datasets in a raw directory, as the workflow's DAG sees them."""

    def __init__(self, raw_dir: str | Path):
        self.raw_dir = Path(raw_dir)
        self.folders = discover(self.raw_dir)
        self.ids = [f.name for f in self.folders]
        self.kinds = dataset_kinds(self.raw_dir)

    def wildcard_pattern(self) -> str:
        """A regex that matches exactly the discovered dataset ids."""
        if not self.ids:
            return "(?!x)x"
        return "|".join(re.escape(i) for i in self.ids)

    def of_kind(self, kind: str) -> list[str]:
        return [i for i in self.ids if self.kinds.get(i) == kind]

    def metadata(self, dataset: str) -> dict:
        """The dataset's ``dataset.yaml`` as a dict ({} when it cannot be read)."""
        try:
            meta = load_yaml(self.raw_dir / dataset / "dataset.yaml")
        except (YamlError, OSError, UnicodeDecodeError):
            return {}
        return meta if isinstance(meta, dict) else {}

    def ingest_inputs(self, dataset: str) -> list[str]:
        """dataset.yaml, every CSV of the folder, and for a lift test the metadata of
        the datasets its characterization refers to (or could, when it is left out)."""
        folder = self.raw_dir / dataset
        files = [folder / "dataset.yaml", *sorted(folder.glob("*.csv"))]
        if self.kinds.get(dataset) == "lift_test":
            char = self.metadata(dataset).get("characterization") or {}
            for part, kind in (("motor", "dynamometer"), ("pump", "pump_stand")):
                refs = [char[part]] if isinstance(char, dict) and part in char else self.of_kind(kind)
                files += [self.raw_dir / r / "dataset.yaml" for r in refs
                          if (self.raw_dir / r / "dataset.yaml").is_file()]
        return [str(f) for f in files]

    def characterization(self, dataset: str) -> dict[str, str]:
        """The motor and pump datasets a lift test was characterised by."""
        from hafo_id.io.validate import resolve_characterization

        return resolve_characterization(self.metadata(dataset), self.kinds)


#: exceptions whose message is meant for the user; anything else is a bug and keeps
#: its traceback.
def _user_errors() -> tuple[type[BaseException], ...]:
    from hafo_id.io.validate import DatasetError

    errors: list[type[BaseException]] = [DatasetError]
    with contextlib.suppress(ImportError):
        from hafo_id.identify import IdentificationError

        errors.append(IdentificationError)
    return tuple(errors)


def run_logged(log_path: str | Path, func, *args, **kwargs):
    """Run ``func(*args, **kwargs)`` for a Snakemake job, logging to ``log_path``.

    A user-facing error is written to the log and to stderr and ends the job with
    exit status 1; other exceptions are logged with their traceback and re-raised.
    """
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(log_path, mode="w")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    try:
        result = func(*args, **kwargs)
        log.info("done")
        return result
    except _user_errors() as exc:
        log.error("%s", exc)
        print(str(exc), file=sys.stderr)
        raise SystemExit(1) from None
    except Exception:
        log.error("unexpected failure:\n%s", traceback.format_exc())
        raise
    finally:
        root.removeHandler(handler)
        handler.close()
