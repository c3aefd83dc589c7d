"""Give summaries written before the scheme was kept their ``scheme``, from the config the run saved.

    python benchmarks/backfill_scheme.py SUMMARY.json [...] --configs DIR [--dry-run]

``distsph analyze`` groups runs into resolution series by column height and
``scheme`` (analysis/figures.series: the keys of report.SCHEME_KEYS). A
summary written before the scheme was kept joins its column's "scheme not
recorded" series, so a new run of the very same settings cannot join it.
This script reads the run's own config (``DIR/NAME.toml``, as the results
folders keep them in ``configs/``), resolves it against today's schema and
adds ``scheme`` as report.scheme_of computes it, with ``scheme_source``
naming the file and the keys the config lacked, which take today's defaults.

It writes nothing where the answer is unsure, and says why:
- no ``DIR/NAME.toml``, or today's schema rejects it;
- the config's delta or tallest column is not the summary's (within 1e-9 m).
Today's defaults of the keys added since (``physics.wall_model`` penalty,
``physics.viscosity`` off, ``time.closing_softening`` 0) are the behaviour the
old runs had; ``time.dt_min_ratio`` only stops a run whose step collapses, and
a finished run's step did not. Reads configs only: it runs no solver.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from backfill_filled import amend_summaries  # noqa: E402
from distsph.analysis.report import SCHEME_KEYS, scheme_of  # noqa: E402
from distsph.config import config_from_dict  # noqa: E402
from distsph.geometry import tallest_block  # noqa: E402
from distsph.schema import ConfigError  # noqa: E402

TOL = 1e-9  # [m] agreement of the config's delta and column with the summary's


def scheme_from_config(summary: dict, configs: Path) -> tuple[dict | None, str]:
    """({scheme, scheme_source} or None, what was found) for ``summary`` from ``configs/NAME.toml``."""
    path = configs / f"{summary['name']}.toml"
    if not path.is_file():
        return None, f"no {path}"
    raw = tomllib.loads(path.read_text())
    try:
        cfg = config_from_dict(raw)
    except ConfigError as exc:
        return None, f"today's schema rejects {path}: {exc}"
    if summary.get("delta") is None or abs(cfg.resolution.delta - summary["delta"]) > TOL:
        return None, f"its config's delta {cfg.resolution.delta} is not the summary's {summary.get('delta')}"
    asked = tallest_block(cfg)[0]
    if summary.get("column_height") is None or abs(asked - summary["column_height"]) > TOL:
        return None, f"its config's column is {asked} m, the summary's {summary.get('column_height')} m"
    scheme = scheme_of(cfg.as_dict())
    given = scheme_of(raw)
    defaulted = sorted(k for k in scheme if k not in given)
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    source = (f"added by benchmarks/backfill_scheme.py from {shown} (the run's config); "
              f"today's defaults for the keys it lacks: {', '.join(defaulted) or 'none'}")
    return {"scheme": scheme, "scheme_source": source}, str(path)


def _scheme_skip(summary: dict) -> str | None:
    if summary.get("scheme") is not None or summary.get("model", "SPH") == "SGN":
        return "has its scheme already (or is an SGN reference): left"
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summaries", nargs="+", type=Path)
    ap.add_argument("--configs", type=Path, required=True, help="folder of the runs' configs, NAME.toml")
    ap.add_argument("--dry-run", action="store_true", help="say what would be added, write nothing")
    args = ap.parse_args(argv)
    configs = args.configs.resolve()
    amend_summaries(args.summaries, _scheme_skip, lambda summary: scheme_from_config(summary, configs),
                    lambda added, why: f"scheme of {len(added['scheme'])} keys ({', '.join(SCHEME_KEYS)}) from {why}",
                    args.dry_run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
