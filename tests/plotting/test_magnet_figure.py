"""The force characteristic names its curves and marks as the other figures do."""

from __future__ import annotations

from magguide.plotting.magnet import plot_force_characteristic


def test_legend_signs_and_names_match_the_other_figures():
    """The legend read "Θ = -2500 A" with a hyphen and "Θ = +0 A", and "backup guides"
    where the gaps figure says "backup guides touch at 0.5 mm"."""
    fig = plot_force_characteristic()
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:5] == ["Θ = −2500 A", "Θ = −1250 A", "Θ = 0 A", "Θ = +1250 A", "Θ = +2500 A"]
    assert "backup guides touch at 0.5 mm" in labels
    assert "δ0 = 3 mm" in ax.get_title()
