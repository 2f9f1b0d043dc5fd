"""Files of a controller comparison: the metrics table (CSV and Markdown), per-case summaries, figures, the damper.

One writer for ``mrdesign machine --compare`` and the pipeline's machine stage, so both folders hold the same files.
"""

from __future__ import annotations

from pathlib import Path

from ..integrity import StrPath
from ..io import write_csv, write_json, write_text
from .compare import Compared, markdown


def write_comparison(
    folder: StrPath, compared: Compared, header: str | None = None, figures: bool = True
) -> list[Path]:
    """Write ``metrics.csv``, ``metrics.md`` (``header``, default `Compared.header`, then the tables),
    ``summary_<case>.json``, the comparison figures and, for a Bouc–Wen damper, its ``damper.toml`` into ``folder``;
    return the files."""
    from .figures import write_comparison_figures

    out = Path(folder)
    files: list[Path] = []
    damper = compared.cases[0].fitted
    if damper is not None and damper.file is not None and Path(damper.file).is_file():
        # the damper beside the results it made: the file it was read from, byte for byte
        files.append(write_text(out / "damper.toml", Path(damper.file).read_text()))
    elif damper is not None:
        files.append(damper.to_toml(out / "damper.toml"))
    text = (compared.header() if header is None else header) + markdown(compared.metrics)
    files += [write_csv(out / "metrics.csv", compared.metrics), write_text(out / "metrics.md", text)]
    if figures:
        files += write_comparison_figures(compared.runs, out)
    for name, (_, summary) in compared.runs.items():
        files.append(write_json(out / f"summary_{name}.json", summary))
    return files
