"""Offline ``dvc plots``: an HTML template with Vega, Vega-Lite and Vega-Embed inlined.

DVC's default page loads those three libraries from a CDN, so ``dvc plots show`` renders
nothing without internet. This writes a template for ``--html-template`` whose single
``<script>`` carries the libraries (bundled by vl-convert, a maintained package that
ships them, instead of vendoring minified JavaScript into the repository). The template
has no ``{scripts}`` placeholder, so DVC adds no CDN tags.

    taec-plots template                 # -> .dvc/tmp/offline_plots.html
    dvc plots show --html-template .dvc/tmp/offline_plots.html
    dvc plots diff quick quick-g09 --html-template .dvc/tmp/offline_plots.html

``taec-plots template --configure`` also sets ``plots.html_template`` in the repository's
``.dvc/config.local``, so that plain ``dvc plots show`` / ``diff`` are offline
(``make setup`` does this).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

from taec.io import atomic_path

__all__ = ["offline_template", "write_offline_template", "main", "DEFAULT_PATH"]

DEFAULT_PATH = Path(".dvc/tmp/offline_plots.html")

_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>DVC plots (offline)</title>
<!-- Vega {vega}, Vega-Lite {vl}, Vega-Embed {embed}: bundled by vl-convert {vlc} -->
<script>(function () {{
{bundle}
}})();</script>
<style>table {{ border-spacing: 15px; }}</style>
</head>
<body>
{{plot_divs}}
</body>
</html>
"""


# What DVC's page expects: the three libraries as globals (vl-convert's default snippet).
_GLOBALS = "window.vegaEmbed = vegaEmbed; window.vega = vega; window.vegaLite = vegaLite;"


def _vegalite_v5() -> str:
    """The newest Vega-Lite 5.x vl-convert offers (DVC's specs declare schema v5)."""
    import vl_convert as vlc

    v5 = [v for v in vlc.get_vegalite_versions() if v.startswith("5.")]
    return max(v5, key=lambda v: tuple(int(p) for p in v.split(".")))


def offline_template() -> str:
    """The HTML template text: libraries inline, one ``{plot_divs}`` placeholder."""
    import vl_convert as vlc

    vl = _vegalite_v5()
    bundle = vlc.javascript_bundle(_GLOBALS, vl_version=vl)
    for placeholder in ("{plot_divs}", "{scripts}", "{refresh_tag}"):
        if placeholder in bundle:  # DVC would substitute into the library text
            raise RuntimeError(f"the bundled JavaScript contains {placeholder}")
    return _PAGE.format(
        vega=vlc.get_vega_version(),
        vl=vl,
        embed=vlc.get_vega_embed_version(),
        vlc=version("vl-convert-python"),
        bundle=bundle,
    )


def write_offline_template(path: str | Path = DEFAULT_PATH) -> Path:
    """Write :func:`offline_template` to ``path`` atomically; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(offline_template(), encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    """``taec-plots template [PATH]``: write the offline template and say how to use it."""
    ap = argparse.ArgumentParser(prog="taec-plots", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("template", help="write the offline HTML template for dvc plots")
    t.add_argument("path", nargs="?", type=Path, default=DEFAULT_PATH)
    t.add_argument(
        "--configure",
        action="store_true",
        help="also set plots.html_template in .dvc/config.local (PATH must be under .dvc/)",
    )
    args = ap.parse_args(argv)
    path = write_offline_template(args.path)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if not args.configure:
        print(f"use: dvc plots show --html-template {path}")
        return 0
    dvc_dir = path.resolve().parent
    while dvc_dir.name != ".dvc":
        if dvc_dir == dvc_dir.parent:
            print(f"error: --configure needs PATH inside a .dvc/ directory, got {path}")
            return 2
        dvc_dir = dvc_dir.parent
    rel = path.resolve().relative_to(dvc_dir).as_posix()  # DVC reads it relative to .dvc/
    cmd = [sys.executable, "-m", "dvc", "config", "--local", "plots.html_template", rel]
    subprocess.run(cmd, cwd=dvc_dir.parent, check=True)
    print(f"dvc plots show / diff now use {path} (plots.html_template in .dvc/config.local)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
