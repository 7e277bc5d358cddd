"""The ``view`` command: a robot in meshcat, served or written as a self-contained page."""
from __future__ import annotations

import sys
from pathlib import Path

import click

from modular_pkm.cli.conventions import command_files, force_option, require_suffix, user_errors


@click.command(short_help="Show URDF in meshcat (served, or as a page).")
@click.argument("urdf", type=click.Path(path_type=Path))
@click.option("--poses", type=click.Path(path_type=Path),
              help="Measurement CSV (header: joint names): animate the forward displacement of its poses.")
@click.option("--compare", type=click.Path(path_type=Path),
              help="A second URDF of the same robot (e.g. calibrated), overlaid as a wireframe ghost.")
@click.option("--actual", type=click.Path(path_type=Path),
              help="With --compare: a third URDF of the same robot (e.g. the actual one, as simulated), "
                   "a violet wireframe; the page then names URDF nominal, --compare calibrated, this actual.")
@click.option("--html", type=click.Path(path_type=Path),
              help="Write a self-contained page (opens offline) instead of serving.")
@click.option("--open", "open_browser", is_flag=True, help="Open the page or the served URL in a browser.")
@click.option("--wait/--no-wait", default=None,
              help="Serve until Ctrl-C (default: when run from a terminal; otherwise write a page and exit).")
@click.option("--magnify", type=click.FloatRange(min=0, min_open=True), default=None, metavar="K",
              help="Draw the leg-end discrepancy segments K times their length (default: a 1-2-5 factor "
                   "that makes the largest about 15 % of the robot's size).")
@click.option("--speed", type=click.FloatRange(min=0, min_open=True), default=2.0, show_default=True,
              help="Playback speed of --poses in poses per second (the page has a speed control too).")
@click.option("--frames", is_flag=True, help="Show the legs' local POE joint frames (a toggle in the page).")
@force_option
@user_errors
def view(urdf: Path, poses, compare, actual, html, open_browser: bool, wait, magnify, speed, frames, force: bool):
    """Show URDF (+ sidecar) in meshcat: modules, platform, spherical joints, loops.

    Without --html it serves meshcat on localhost, prints the URL and keeps
    serving until Ctrl-C. Run without a terminal (a script, CI) it writes the
    page to a temp file instead and says where, rather than block.
    """
    from modular_pkm.viz.scene import default_html_path, show

    if wait is None:
        wait = sys.stdin.isatty() and sys.stdout.isatty()
    serve = html is None and wait
    if actual is not None and compare is None:
        raise click.UsageError("--actual needs --compare (the calibrated model to stand beside)")
    # the page is view's only output: checked here, written atomically by show()
    command_files(inputs=[poses], robots_in=[urdf, compare, actual], outputs=[html], force=force)
    require_suffix(html, "--html", (".html", ".htm"))
    shown = show(urdf, poses=poses, compare=compare, actual=actual, html=html, open_browser=open_browser,
                 serve=serve, echo=click.echo, magnify=magnify, speed=speed, frames=frames)
    if not serve and html is None and shown.html_path is None:
        # a fresh private folder, never a path built from names in the robot's files
        path = shown.write_html(default_html_path())
        click.echo(f"not serving (no terminal; --wait to serve): wrote {path}")
    if serve:
        click.echo(f"meshcat: {shown.url}  (Ctrl-C to stop)")
        try:
            shown.wait()
        finally:
            shown.close()
        click.echo("stopped")
