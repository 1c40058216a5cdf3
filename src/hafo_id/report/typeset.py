"""The Typst compile: the gathered data as ``data.json`` beside the template
(``templates/report.typ``, which reads it with Typst's ``json()``), compiled offline
with the bundled fonts only, as PDF/A-2b.
"""

from __future__ import annotations

import datetime as _dt
import json
from importlib import resources
from pathlib import Path


def _template() -> str:
    return resources.files("hafo_id.report").joinpath("templates", "report.typ").read_text()


def compile_report(data: dict, build_dir: Path, out_pdf: str | Path, built: _dt.datetime) -> Path:
    """Write ``data`` as data.json beside the template in ``build_dir`` and compile it
    with Typst into ``out_pdf`` (written atomically)."""
    import typst

    build_dir = Path(build_dir)
    (build_dir / "data.json").write_text(json.dumps(data, indent=1, ensure_ascii=False))
    (build_dir / "report.typ").write_text(_template())
    out_pdf = Path(out_pdf)
    out_pdf.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_pdf.with_name(f".{out_pdf.name}.tmp")
    typst.compile(str(build_dir / "report.typ"), output=str(tmp), root=str(build_dir),
                  ignore_system_fonts=True, sys_inputs={"data": "data.json"},
                  pdf_standards="a-2b", timestamp=int(built.timestamp()))
    tmp.replace(out_pdf)
    return out_pdf
