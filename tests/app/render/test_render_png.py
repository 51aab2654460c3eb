"""The plan PNG, checked through its matplotlib artists: legend, sorties, labels, wording."""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
import pytest
from matplotlib.offsetbox import AnchoredOffsetbox
from render_cases import city, matrix_body, planar_body, planned, synthetic

from app.render.layout import PALETTE, duration, plural, vehicle_label
from app.render.png import (
    GID_ARROW,
    GID_LABEL,
    GID_SORTIE,
    GID_SORTIE_TAG,
    LABEL_MAX_DELIVERIES,
    LEGEND_MAX_SORTIES,
    plan_figure,
    write_plan_png,
)


@pytest.fixture
def figure():
    made = []

    def draw(req, resp):
        fig = plan_figure(req, resp)
        made.append(fig)
        return fig

    yield draw
    for fig in made:
        plt.close(fig)


def _gid(fig, gid):
    ax = fig.axes[0]
    return [a for a in (*ax.lines, *ax.texts, *ax.patches) if a.get_gid() == gid]


def _all_text(fig) -> str:
    texts = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    return "\n".join(t for t in texts if isinstance(t, str))


def test_one_line_and_one_legend_entry_per_sortie(figure) -> None:
    req, resp = planned(city(15))
    fig = figure(req, resp)
    assert len(_gid(fig, GID_SORTIE)) == len(resp.sorties) > 1
    sorties_legend, markers_legend = fig.legends
    entries = [t.get_text() for t in sorties_legend.get_texts()]
    assert len(entries) == len(resp.sorties)
    for k, (text, s) in enumerate(zip(entries, resp.sorties, strict=True)):
        assert text.startswith(f"S{k} ")  # the JSON's own index
        assert f"{100 * s.battery_fraction:.0f} % battery" in text
        assert f"{s.energy_j / 3600:.0f} Wh" in text and s.drone in text
    colours = [line.get_color() for line in _gid(fig, GID_SORTIE)]
    assert len(set(colours)) == len(colours)  # one colour per sortie (fewer than the palette)
    marker_entries = [t.get_text() for t in markers_legend.get_texts()]
    assert any(e.startswith("unserved (1)") for e in marker_entries)
    assert sum("kg" in e for e in marker_entries) >= 2  # the payload size key


def test_arrows_scale_bar_and_north_arrow(figure) -> None:
    req, resp = planned(city(15))
    fig = figure(req, resp)
    legs = sum(len(s.legs) for s in resp.sorties)
    assert len(_gid(fig, GID_ARROW)) == legs  # every leg below the arrow limit
    ax = fig.axes[0]
    bars = [a for a in ax.artists if isinstance(a, AnchoredOffsetbox)]
    assert len(bars) == 1
    assert any(t.get_text() == "N" and t.arrow_patch is not None for t in ax.texts
               if hasattr(t, "arrow_patch"))  # fmt: skip


def test_labels_never_overlap(figure) -> None:
    # A dense plan: 44 of 50 deliveries crowd a small disc (the other six set the extent),
    # so the placement must move labels and leave some out.
    body = city(50)
    for d in body["deliveries"][:44]:
        d["lat"] = 38.54 + (d["lat"] - 38.54) * 0.15
        d["lon"] = -121.76 + (d["lon"] + 121.76) * 0.15
    req, resp = synthetic(body, per_sortie=6)
    fig = figure(req, resp)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    labels = _gid(fig, GID_LABEL)
    assert len(labels) >= 10
    boxes = [t.get_window_extent(renderer) for t in labels]
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b)
    placed = {t.get_text() for t in labels}
    left_out = len(req.deliveries) - len(placed)
    assert left_out > 0
    assert f"{plural(left_out, 'label')} left out" in _all_text(fig)
    ax_box = fig.axes[0].get_window_extent(renderer)
    assert all(ax_box.x0 <= b.x0 and b.x1 <= ax_box.x1 for b in boxes)


def test_two_hundred_deliveries_stay_readable(figure, tmp_path) -> None:
    req, resp = synthetic(city(200), per_sortie=5)
    assert len(resp.sorties) > len(PALETTE)
    fig = figure(req, resp)
    labels = [t.get_text() for t in _gid(fig, GID_LABEL)]
    assert labels == [u.id for u in resp.unserved]  # only the unserved keep a label
    text = _all_text(fig)
    assert f"Labels left out above {LABEL_MAX_DELIVERIES} deliveries" in text
    assert len(_gid(fig, GID_ARROW)) == len(resp.sorties)  # first leg of each only
    # Colours cycle, so each sortie is tagged "S<k>"; tags and labels never overlap.
    tags = _gid(fig, GID_SORTIE_TAG)
    assert {t.get_text() for t in tags} <= {f"S{k}" for k in range(len(resp.sorties))}
    assert len(tags) >= 0.8 * len(resp.sorties)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in (*tags, *_gid(fig, GID_LABEL))]
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b)
    assert all(line.get_linewidth() < 1.2 for line in _gid(fig, GID_SORTIE))
    entries = fig.legends[0].get_texts()
    assert len(entries) == min(len(resp.sorties), LEGEND_MAX_SORTIES) + (
        len(resp.sorties) > LEGEND_MAX_SORTIES
    )
    path = write_plan_png(req, resp, tmp_path / "p.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_more_sorties_than_a_legend_holds_get_a_readable_summary_per_drone(figure) -> None:
    req, resp = synthetic(city(200), per_sortie=2)
    assert len(resp.sorties) > LEGEND_MAX_SORTIES
    fig = figure(req, resp)
    legend = fig.legends[0]
    drones = {vehicle_label(s, req) for s in resp.sorties}
    entries = [t.get_text() for t in legend.get_texts()]
    assert len(entries) == len(drones)
    assert all(t.get_fontsize() >= 6.5 for t in legend.get_texts())  # readable, not 5 pt
    assert "too many to list" in legend.get_title().get_text()
    # The per-drone counts add up to the plan.
    total = sum(int(e.split(": ")[1].split(" sortie")[0]) for e in entries)
    assert total == len(resp.sorties)


def test_matrix_plan_says_layout_not_axes_and_plurals(figure) -> None:
    req, resp = planned(matrix_body())
    fig = figure(req, resp)
    text = _all_text(fig)
    assert "MDS axis" not in text
    assert "not to scale" in fig.axes[0].get_xlabel()
    assert fig.axes[0].get_xticks().size == 0
    title = fig._suptitle.get_text()
    n = len(resp.sorties)
    assert plural(n, "sortie") in title
    if n == 1:
        assert "1 sorties" not in title


def test_planar_plan_in_km_with_times_in_legend(figure) -> None:
    req, resp = synthetic(planar_body(9), per_sortie=4, times=True)
    fig = figure(req, resp)
    assert "x from hub (km)" == fig.axes[0].get_xlabel()
    entries = [t.get_text() for t in fig.legends[0].get_texts()]
    assert all("-" in e.rsplit(",", 1)[-1] for e in entries)  # "h:mm-h:mm" of each sortie
    assert "makespan" in fig._suptitle.get_text()


def test_plural_helper() -> None:
    assert plural(1, "sortie") == "1 sortie"
    assert plural(3, "sortie") == "3 sorties"
    assert plural(1, "delivery", "deliveries") == "1 delivery"
    assert plural(0, "delivery", "deliveries") == "0 deliveries"
    assert duration(34 * 60 + 10) == "34 min"
    assert duration(4 * 3600 + 5 * 60) == "4 h 05 min"


def test_nothing_served_is_drawn_and_explained(figure) -> None:
    req, resp = synthetic(city(120), per_sortie=5)
    reasons = [{"id": d.id, "reason": "no drone carries it"} for d in req.deliveries]
    nothing = resp.model_copy(update={"sorties": [], "unserved": reasons})
    nothing = type(resp).model_validate(nothing.model_dump(by_alias=True))
    fig = figure(req, nothing)
    assert _gid(fig, GID_SORTIE) == []
    assert _gid(fig, GID_LABEL) == []  # 120 unserved: too many to label
    assert "and 116 more" in _all_text(fig)
    assert "0 sorties" in fig._suptitle.get_text()
