"""Report section: the paper's design over a realistic acoustic link (issue 17, point 3).

The paper assumes the followers receive the leader's position continuously. Acoustic
modems deliver it at a low rate, late and with losses; the followers hold the last
received value (:class:`symform.sim.broadcast.BroadcastLink`). This section sweeps rate x
packet loss (and the delay at one rate) with :func:`symform.sim.structured.broadcast_sweep`
on the paper's spec and reports the final formation error and the verdict of each cell.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from symform.report.document import Document, format_number

__all__ = ["RATES_HZ", "LOSSES", "DELAYS_S", "section_broadcast", "broadcast_figure"]

#: Broadcast rates (Hz), packet-loss probabilities and delays (s) of the sweep.
RATES_HZ = (0.05, 0.1, 0.25, 1.0, 4.0)
LOSSES = (0.0, 0.25, 0.5, 0.75)
DELAYS_S = (0.0, 1.0, 2.0, 5.0)
#: Rate at which the delay is varied.
DELAY_RATE_HZ = 1.0


def _verdict(row: dict[str, Any]) -> str:
    if row["diverged"]:
        return "diverged"
    return "converged" if row["converged"] else "bounded lag"


def broadcast_figure(rows: list[dict[str, Any]], stem: Path) -> list[Path]:
    """Heat map of the final |formation error| over rate x loss (PNG + SVG at ``stem``)."""
    import matplotlib.pyplot as plt

    from symform._style import style
    from symform.sim.plotting import save

    rates = sorted({r["rate"] for r in rows})
    losses = sorted({r["packet_loss"] for r in rows})
    grid = np.full((len(rates), len(losses)), np.nan)
    for r in rows:
        grid[rates.index(r["rate"]), losses.index(r["packet_loss"])] = r["final_formation_error"]
    with style():
        fig, ax = plt.subplots(figsize=(5.2, 3.4))
        logs = np.log10(np.maximum(grid, 1e-3))
        image = ax.imshow(logs, origin="lower", aspect="auto", cmap="viridis")
        lo, hi = float(np.nanmin(logs)), float(np.nanmax(logs))
        verdicts = {(r["rate"], r["packet_loss"]): _verdict(r) for r in rows}
        for i, rate in enumerate(rates):
            for j, loss in enumerate(losses):
                bright = (logs[i, j] - lo) > 0.6 * (hi - lo)  # viridis is light at the top
                label = format_number(grid[i, j], "{:.2f}")
                if verdicts[(rate, loss)] == "diverged":
                    label += "\ndiverged"
                ax.text(j, i, label, ha="center", va="center", fontsize=7,
                        color="black" if bright else "white")
        ax.set_xticks(range(len(losses)), [format_number(x, "{:g}") for x in losses])
        ax.set_yticks(range(len(rates)), [format_number(x, "{:g}") for x in rates])
        ax.set_xlabel("packet-loss probability")
        ax.set_ylabel("broadcast rate (Hz)")
        ax.set_title("final |formation error| (m), zero delay")
        fig.colorbar(image, ax=ax, label="log10 of the error (m)")
    return save(fig, stem)


def section_broadcast(doc: Document, ctx: Any) -> None:
    """The rate x loss sweep and the delay row, with the figure (the report's section)."""
    from symform.fleet import FleetSpec
    from symform.sim.structured import broadcast_sweep

    doc.heading("A realistic broadcast: rate, delay and packet loss", level=3)
    doc.text("Regenerate with `symform simulate --comm-rate 1 --comm-delay 2 --packet-loss 0.25 "
             "--json` (one cell) or `python -c \"from symform.fleet import FleetSpec; from "
             "symform.sim.structured import broadcast_sweep as b; print(b(FleetSpec(), "
             "[0.05, 0.1, 0.25, 1, 4], [0, 0.25, 0.5, 0.75]))\"` (the grid). The paper assumes "
             "a continuous link. Here each follower "
             "receives the leader's position at the given rate, late by the given delay, each "
             "packet lost with the given probability (seeded), and holds the last received "
             "position; before its first packet it only follows its path. Same initial "
             "condition as Figure 2 (seed 0), 600 s.")
    spec = FleetSpec.from_cli()
    rows = broadcast_sweep(spec, RATES_HZ, LOSSES)
    delays = [broadcast_sweep(spec, [DELAY_RATE_HZ], [0.0], delay=d)[0] for d in DELAYS_S]
    ctx.figures += broadcast_figure(rows, ctx.figure_dir / "broadcast")
    doc.image("figures/broadcast.png", "Final formation error over broadcast rate and packet "
              "loss (no delay)")
    doc.table(["rate (Hz)", *(f"loss {format_number(x, '{:g}')}" for x in LOSSES)],
              [[format_number(rate, "{:g}"),
                *(f"{format_number(r['final_formation_error'], '{:.2f}')} m ({_verdict(r)})"
                  for r in rows if r["rate"] == rate)]
               for rate in sorted({r["rate"] for r in rows})])
    doc.table(["delay (s)", "final |formation error| (m)", "peak (m)", "verdict"],
              [[format_number(d, "{:g}"), format_number(r["final_formation_error"], "{:.2f}"),
                format_number(r["peak_formation_error"], "{:.2f}"), _verdict(r)]
               for d, r in zip(DELAYS_S, delays)])
    speed = float(spec.speed)
    diverged = [r for r in rows + delays if r["diverged"]]
    doc.text(
        "A held position is stale by the delay plus, on average, half a broadcast period, "
        f"so a follower settles behind its slot by roughly speed x (delay + 1/(2 rate)) "
        f"(at {format_number(speed, '{:g}')} m/s and 1 Hz: about "
        f"{format_number(speed * 0.5, '{:.2g}')} m, plus {format_number(speed, '{:g}')} m "
        "per second of delay); losses lengthen the effective period. The cells marked "
        "'bounded lag' keep that steady offset instead of converging to the 0.1 m tolerance"
        + (": none of them diverged, so the certified design stays stable over the whole "
           "grid and what the link costs is accuracy, not stability."
           if not diverged else
           f"; {len(diverged)} cell(s) diverged: there the certified design stops "
           "converging.")
    )
