"""Colours and labels shared by the figures, after the thesis's figures (Figs. 16, 22, 27, 36):
input neurons dark grey, hidden neurons light grey, bias neurons blue, the σ circle and phase
line grey, the feedback circle green (φ > 0) or red (φ < 0). The thesis draws output neurons in
an intermediate grey, which is hard to tell from the inputs in a dense cloud; here they are
orange (Okabe-Ito's colour-blind-safe orange)."""

from __future__ import annotations

from senmp.model.network import KIND_BIAS, KIND_HIDDEN, KIND_INPUT, KIND_OUTPUT

KIND_COLOURS = {
    KIND_INPUT: "#262626",
    KIND_OUTPUT: "#e69f00",
    KIND_HIDDEN: "#b0b0b0",
    KIND_BIAS: "#1f5fd6",
}
KIND_LABELS = {
    KIND_INPUT: "input neuron",
    KIND_OUTPUT: "output neuron",
    KIND_HIDDEN: "hidden neuron",
    KIND_BIAS: "bias neuron",
}
# drawing order: the many hidden neurons underneath, bias on top
KIND_ORDER = (KIND_HIDDEN, KIND_OUTPUT, KIND_INPUT, KIND_BIAS)

SIGMA_COLOUR = "#4d4d4d"
FEEDBACK_POSITIVE = "#1a9641"
FEEDBACK_NEGATIVE = "#d7191c"
RUN_COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)
PLANE_UNITS = "plane units"


def run_colour(i: int) -> str:
    return RUN_COLOURS[i % len(RUN_COLOURS)]
