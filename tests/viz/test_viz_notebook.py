"""The notebook figures (``senmp.viz.fitness`` …): what Jupyter shows inline, from a path, a
record or a Run; and a configuration built in Python round-trips through its XML."""

from __future__ import annotations

import base64
import io
import subprocess
import sys
from pathlib import Path

import pytest

import senmp
import senmp.viz
from senmp.config import loads_config
from senmp.errors import SenmpError
from senmp.run import Run, load_run

pytest.importorskip("matplotlib")


XOR = Path(__file__).resolve().parents[2] / "examples" / "thesis" / "xor.xml"


@pytest.fixture(scope="module")
def xor_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("nb") / "xor"
    config = senmp.load_config(XOR).with_system(stopifoptimal=False).with_epochs(12)
    run = Run(config, seed=2, out=out)
    run.run()
    return run


def test_the_figures_come_from_a_run_a_path_or_a_record(xor_run):
    from matplotlib.figure import Figure

    for given in (xor_run, xor_run.directory.path, load_run(xor_run.directory.path)):
        for fig in (senmp.viz.fitness(given), senmp.viz.diameter(given),
                    senmp.viz.distribution(given, 5)):
            assert isinstance(fig, Figure) and fig.axes
    fig = senmp.viz.distribution(xor_run, [1, 5, 12])
    assert "12" in " ".join(ax.get_title() for ax in fig.axes)


def test_the_animation_shows_inline(xor_run, tmp_path):
    from PIL import Image

    anim = senmp.viz.animate(xor_run, frames=6, size=160)
    html = anim._repr_html_()
    assert html.startswith("<video") or html.startswith("<img")
    encoded = html.split("base64,")[1].split('"')[0]
    data = base64.b64decode(encoded)
    assert data == anim.data
    if anim.mime == "image/gif":
        with Image.open(io.BytesIO(data)) as img:
            assert img.n_frames == 6
    else:
        assert data[4:8] == b"ftyp"  # an MP4 file
    saved = anim.save(tmp_path / ("m.mp4" if anim.mime == "video/mp4" else "m.gif"))
    assert saved.read_bytes() == data
    with pytest.raises(SenmpError, match="save it as"):
        anim.save(tmp_path / "m.webm")


def test_a_run_without_a_directory_says_what_to_give(thesis_file):
    run = Run(senmp.load_config(thesis_file("xor")).with_epochs(1), seed=1)
    with pytest.raises(SenmpError, match=r"give Run\(\.\.\., out=DIR\)"):
        senmp.viz.fitness(run)


def test_importing_the_command_line_loads_no_matplotlib():
    code = ("import sys, senmp.cli, senmp.viz.cli, senmp.viz; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


def test_a_configuration_changed_in_python_round_trips_through_its_xml(thesis_file):
    config = (senmp.load_config(thesis_file("dpv")).with_epochs(50)
              .with_senmp(configs=12, seed=9).with_system(time=5000))
    again = loads_config(config.to_xml(), "<round trip>")
    assert again == config and again.to_xml() == config.to_xml()
