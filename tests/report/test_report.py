"""The report without a browser: content, self-containment, hash, errors, atomic writes."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import re
import stat
from datetime import UTC, datetime
from html.parser import HTMLParser

import pytest

import magguide
from magguide.errors import ConfigError
from magguide.report import (
    build_report,
    canonical_json,
    config_hash,
    effective_configuration,
    write_report,
)
from magguide.report.html import fmt_number, strip_unit, table, unit_of
from magguide.report.template import CSP

FIXED = datetime(2024, 1, 2, 3, 4, tzinfo=UTC)


class _Collect(HTMLParser):
    """Collect tags, attributes and the text of a document."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def parse(html: str) -> _Collect:
    p = _Collect()
    p.feed(html)
    p.close()
    return p


@pytest.fixture(scope="module")
def model_report() -> str:
    return build_report(generated=FIXED)


def test_document_references_nothing_external(model_report):
    doc = parse(model_report)
    names = {t for t, _ in doc.tags}
    assert not names & {"script", "link", "iframe", "object", "embed", "base"}
    for tag, attrs in doc.tags:
        for key in ("src", "href", "srcset", "poster", "data", "action"):
            value = attrs.get(key)
            if value is None:
                continue
            assert value.startswith(("data:", "#")), f"<{tag} {key}={value[:40]}> is external"
    # CSS may not pull anything in either
    assert "@import" not in model_report and "url(" not in model_report
    assert f'content="{CSP}"' in model_report


def test_every_image_is_a_decodable_png(model_report):
    imgs = [a for t, a in parse(model_report).tags if t == "img"]
    assert imgs, "the model report has at least the magnet figure"
    for attrs in imgs:
        src = attrs["src"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        width = int.from_bytes(data[16:20], "big")
        assert width > 300
        assert attrs["alt"]


def test_header_has_version_and_hash_of_effective_configuration(model_report):
    config = effective_configuration(magguide.default_params(), controller="digital")
    digest = hashlib.sha256(
        json.dumps(config, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()
    ).hexdigest()
    assert config_hash(config) == digest
    assert digest in model_report
    assert f"<code>{magguide.__version__}</code>" in model_report
    assert "2024-01-02 03:04 UTC" in model_report


def test_hash_changes_with_any_parameter_and_not_with_key_order():
    base = magguide.default_params()
    h0 = config_hash(effective_configuration(base))
    h1 = config_hash(effective_configuration(base.with_overrides({"car": {"mass": 901.0}})))
    assert h0 != h1
    a = {"x": 1, "y": {"b": 2.5, "a": [1, 2]}}
    b = {"y": {"a": [1, 2], "b": 2.5}, "x": 1}
    assert canonical_json(a) == canonical_json(b)
    assert config_hash(a) == config_hash(b)


def test_every_parameter_appears_with_its_unit(model_report):
    p = magguide.default_params()
    text = model_report
    for section, values in p.to_dict().items():
        model = type(getattr(p, section))
        for key in values:
            assert f"<code>{section}.{key}</code>" in text
            unit = unit_of(model.model_fields[key].description)
            assert unit, f"{section}.{key} has no unit in its description"


def _param_row(html: str, key: str) -> str:
    """The parameter table's row of ``key`` (there must be one)."""
    row = re.search(rf"<tr><td><code>{re.escape(key)}</code>.*?</tr>", html)
    assert row is not None, f"no row for {key}"
    return row.group(0)


def _report_with(tmp_path, toml: str) -> str:
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    return build_report(params=cfg, generated=FIXED)


def test_changed_parameters_are_marked(tmp_path):
    html = _report_with(tmp_path, "[car]\nmass = 1234.0\n")
    row = _param_row(html, "car.mass")
    assert "1234" in row and "changed" in row
    assert "changed" not in _param_row(html, "coil.turns")


def test_nested_parameter_tables_get_a_row_per_key(model_report, tmp_path):
    """controller.comfort and sensors.accelerometers were one value each, a dict of 300
    characters on one line (a numeric cell does not wrap) that pushed the [controller]
    and [sensors] tables' value, unit and meaning columns out of view."""
    values = re.findall(r'<td class="num">(.*?)</td>', model_report)
    assert values and max(len(re.sub(r"<[^>]+>", "", v)) for v in values) < 40
    assert "{&#x27;" not in model_report  # no dict written out as a value
    for key, unit in (("controller.comfort.weight", "-"), ("controller.comfort.speed", "m/s"),
                      ("sensors.accelerometers.bandwidth", "Hz")):  # fmt: skip
        assert f"<td>{unit}</td>" in _param_row(model_report, key), key
    html = _report_with(tmp_path, "[controller.comfort]\nweight = 20.0\n")
    row = _param_row(html, "controller.comfort.weight")
    assert ">20<" in row and "changed" in row
    assert "changed" not in _param_row(html, "controller.comfort.speed")


def test_linearisation_values_are_the_models(model_report):
    lin = magguide.linearize()
    assert fmt_number(lin.F0) in model_report
    assert fmt_number(lin.F_delta) in model_report
    assert fmt_number(lin.L) in model_report


def test_svg_figures_are_inline(tmp_path):
    html = build_report(figure_format="svg", generated=FIXED)
    doc = parse(html)
    assert not [a for t, a in doc.tags if t == "img"]
    svgs = [a for t, a in doc.tags if t == "svg"]
    assert svgs and all(a.get("aria-label") for a in svgs)
    assert "<?xml" not in html and "<!DOCTYPE svg" not in html


def test_number_formatting():
    assert fmt_number(449.47) == "449.5"
    assert fmt_number(-1.195e5) == "−1.195 × 10<sup>5</sup>"
    assert fmt_number(3.34e-3) == "0.00334"
    assert fmt_number(7.52e-4) == "7.52 × 10<sup>−4</sup>"
    assert fmt_number(9.99996e4) == "1 × 10<sup>5</sup>"
    assert fmt_number(complex(-5.8, 122.9)) == "−5.8 + 122.9j"
    assert fmt_number(complex(-5.8, -122.9)) == "−5.8 − 122.9j"
    assert fmt_number(float("nan")) == "–"
    assert fmt_number(True) == "yes"
    assert fmt_number(-3) == "−3"
    assert fmt_number((0.0, 0.65, 1.4)) == "(0, 0.65, 1.4)"


def test_units_from_descriptions():
    assert unit_of("rails at y = ±b [m]") == "m"
    assert unit_of("no unit here") == ""
    assert strip_unit("rails at y = ±b [m]") == "rails at y = ±b"


def test_a_range_after_the_unit_is_not_taken_for_it(model_report):
    """The [controller] and [sensors] tables showed "1e-9, 0.05" as the unit of
    controller.lqr_max_gap_deviation and cut its meaning to "…deviation [m], in"."""
    described = "Bryson: allowed gap deviation [m], in [1e-9, 0.05]"
    assert unit_of(described) == "m"
    assert strip_unit(described) == "Bryson: allowed gap deviation, in [1e-9, 0.05]"
    assert unit_of("poles [rad/s]: x = [-30, -45], complex as [re, im] pairs") == "rad/s"
    row = re.search(
        r"<code>controller\.lqr_max_gap_deviation</code></td><td[^>]*>.*?</td>"
        r"<td>([^<]*)</td><td><span class=\"desc\">([^<]*)</span>",
        model_report,
    )
    assert row is not None and row.groups() == (
        "m",
        "Bryson: allowed gap deviation, in [1e-9, 0.05]",
    )
    p = magguide.default_params()
    for section, values in p.to_dict().items():
        model = type(getattr(p, section))
        for key in values:
            assert "," not in unit_of(model.model_fields[key].description), (section, key)


def test_table_escapes_text_and_aligns_numbers():
    html = table(["name", "value [N]"], [["<b>", 1.0], ["x", 2.5]])
    assert "&lt;b&gt;" in html
    assert '<th class="num">value [N]</th>' in html
    assert html.count('<td class="num">') == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"figure_format": "jpg"}, "figure format 'jpg'"),
        ({"controller": "analog", "scenario": "wall-impact"}, "controller = 'analog'"),
        ({"duration": -1.0, "scenario": "wall-impact"}, "duration = -1.0"),
        ({"params": 3}, "params = int"),
    ],
)
def test_bad_input_raises_one_line_error(kwargs, message):
    with pytest.raises(ConfigError) as exc:
        build_report(**kwargs)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_bad_config_file_leaves_no_file(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[car]\nmass = -5\n")
    out = tmp_path / "r.html"
    with pytest.raises(ConfigError, match="car.mass"):
        write_report(out, params=cfg)
    assert list(tmp_path.iterdir()) == [cfg]


def test_write_report_is_atomic_and_refuses_wrong_suffix(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match=r"\.html"):
        write_report(tmp_path / "r.pdf")
    out = tmp_path / "sub" / "r.html"
    mask = os.umask(0o022)
    try:
        assert write_report(out, generated=FIXED) == out
    finally:
        os.umask(mask)
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert stat.S_IMODE(out.stat().st_mode) == 0o644, "an ordinary file, not mkstemp's 0600"
    before = out.read_bytes()

    import magguide.report.build as build

    def explode(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(build.os, "replace", explode)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(out, params=magguide.default_params().with_overrides({"car": {"mass": 1.0}}))
    assert out.read_bytes() == before, "a failed write must leave the old file intact"
    assert sorted(p.name for p in out.parent.iterdir()) == ["r.html"], "no temporary left"


def test_design_section_shows_the_designs_poles_gains_and_margins(model_report):
    from magguide.control.design import design_controller
    from magguide.report.html import fmt_number as f

    d = design_controller(sample_rate=magguide.default_params().controller.sample_rate)
    section = model_report[model_report.index('<section id="design">') :]
    section = section[: section.index("</section>")]
    assert "digital, zero-order hold at 10000 Hz" in section
    for cd in d.coordinates:
        for pole in cd.closed_loop_poles:
            assert f(pole.real) in section
        for k in cd.gains:
            assert f(k) in section
        assert f(cd.margins.phase_margin_deg) in section
    alts = [a["alt"] for t, a in parse(section).tags if t == "img"]
    assert any(a.startswith("Pole map") for a in alts)
    assert any(a.startswith("Loop transfer") for a in alts)
    assert "stable" in section


def test_continuous_design_when_asked():
    html = build_report(controller="continuous", generated=FIXED)
    assert "continuous (the paper" in html
    assert "zero-order hold" not in html
