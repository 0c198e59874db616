"""The viewer's page (`ppc-swarm view`): panel widgets over holoviews plots, served by bokeh.

One page per browser session, each with its own read-only `RunView`:

- the formation at the time slider's sample, edges coloured by their generator-funnel
  margin (1 at the centre, 0 on the boundary); above `DATASHADE_ABOVE` agents the server
  rasterises agents and edges with datashader, so the browser receives an image whatever n
  is, re-rendered on zoom;
- the per-sample summaries over time, with the slider's time marked;
- a pick: a click on the formation (the nearest agent), the search box ("agent 12",
  "edge 5"), or "closest edge" (the edge nearest to its funnel at the worst sample of the
  run); an agent's φ, q and s against ±ϱ, or an edge's ϖ against its funnel, over time;
- a live file (SWMR) is followed: the slider grows as samples arrive.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .data import RunView, parse_pick

#: Above this many recorded agents the formation is rasterised on the server (datashader).
DATASHADE_ABOVE = 3000
#: The margin colour map: red at the funnel's boundary, green at its centre.
MARGIN_CMAP = "RdYlGn"
#: Heights (px) of the formation and summaries row, and of the picked series row.
PLOT_HEIGHT, SERIES_HEIGHT = 480, 280
#: Width and height (px) of the formation's frame.
FRAME, FRAME_HEIGHT = 460, 360
#: How often a live file is polled (ms).
POLL_MS = 1000


def equal_scale(xy: np.ndarray, aspect: float, pad: float = 0.1
                ) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits showing every point of ``xy`` [m, 2] (m) at equal scale in a frame of
    width/height ``aspect``, with ``pad`` of the extent around."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre = (lo + hi) / 2
    half_x = max((hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2 * aspect, 1e-9) * (1 + pad)
    half_y = half_x / aspect
    return ((centre[0] - half_x, centre[0] + half_x), (centre[1] - half_y, centre[1] + half_y))


def build_page(path: str | Path):
    """The page of one browser session over the run file ``path`` (a panel layout)."""
    import holoviews as hv
    import panel as pn
    from bokeh.core.validation import silence
    from bokeh.core.validation.warnings import FIXED_SIZING_MODE

    hv.extension("bokeh", logo=False)
    silence(FIXED_SIZING_MODE, True)  # the formation's frame is fixed for its equal scale
    view = RunView(path)
    pn.state.on_session_destroyed(lambda _ctx: view.close())
    big = view.ids.size > DATASHADE_ABOVE

    header = pn.pane.Markdown(f"### ppc-swarm view\n{view.describe()}", name="header")
    slider = pn.widgets.IntSlider(name="sample", start=0, end=max(0, view.samples - 1),
                                  value=0, width=420)
    clock = pn.pane.Markdown("", name="clock")
    search = pn.widgets.TextInput(name="pick an agent or an edge",
                                  placeholder="agent 12, edge 5, or 12", width=260)
    closest = pn.widgets.Button(name="closest edge", button_type="primary")
    picked = pn.pane.Markdown("click an agent, or type one in the search box", name="picked")
    state = {"pick": None}
    tick = pn.widgets.IntInput(value=0, visible=False)  # bumped when the pick changes
    grown = pn.widgets.IntInput(value=0, visible=False)  # bumped when samples arrive

    tap = hv.streams.Tap(x=np.nan, y=np.nan)

    @functools.lru_cache(maxsize=2)
    def snapshot(k: int):
        """The formation at sample ``k`` (its edges, agents and highlight share one read)."""
        return view.snapshot(k)

    def sample(k) -> int:
        return min(int(k), view.samples - 1)

    def edges_at(k: int):
        snap = snapshot(sample(k))
        return hv.Segments((*snap.segments.T, np.nan_to_num(snap.margin, nan=1.0)),
                           kdims=["x0", "y0", "x1", "y1"], vdims=["margin"])

    def agents_at(k: int):
        snap = snapshot(sample(k))
        limits = equal_scale(snap.xy, FRAME / FRAME_HEIGHT)
        title = f"t = {snap.t:.4g} s" + (" (x-y of a formation in space)"
                                          if view.dimension == 3 else "")
        return hv.Points((snap.xy[:, 0], snap.xy[:, 1], snap.ids), kdims=["x", "y"],
                         vdims=["agent"]).opts(title=title, xlim=limits[0], ylim=limits[1])

    def highlight(k: int, _tick: int):
        """The picked agent ringed, or the picked edge drawn thick, at sample ``k``."""
        snap, pick = snapshot(sample(k)), state["pick"]
        ring = hv.Points([], kdims=["x", "y"]).opts(size=16, fill_alpha=0, line_color="black",
                                                    line_width=2)
        thick = hv.Segments([], kdims=["x0", "y0", "x1", "y1"]).opts(color="black",
                                                                      line_width=4)
        if pick is not None and pick[0] == "agent":
            c = int(np.searchsorted(snap.ids, pick[1]))
            ring = ring.clone(data=snap.xy[c:c + 1])
        elif pick is not None:
            thick = thick.clone(data=snap.segments[np.nonzero(snap.edge_ids == pick[1])[0]])
        return ring * thick

    edges = hv.DynamicMap(pn.bind(edges_at, slider))
    agents = hv.DynamicMap(pn.bind(agents_at, slider))
    tap.source = agents
    if big:  # rasterised on the server, again at every zoom (RangeXY)
        import datashader as ds
        from holoviews.operation.datashader import dynspread, rasterize

        drawn = rasterize(edges, aggregator=ds.min("margin")).opts(
            cmap=MARGIN_CMAP, clim=(0, 1), colorbar=True, clabel="funnel margin") * dynspread(
            rasterize(agents, aggregator=ds.count()).opts(cmap=["#1f3b73"], alpha=0.8))
    else:
        drawn = edges.opts(color="margin", cmap=MARGIN_CMAP, clim=(0, 1), colorbar=True,
                           clabel="funnel margin", line_width=2) * agents.opts(
            size=7 if view.ids.size < 200 else 3, color="#1f3b73", tools=["hover", "tap"])
    picture = (drawn * hv.DynamicMap(pn.bind(highlight, slider, tick))).opts(
        hv.opts.Overlay(frame_width=FRAME, frame_height=FRAME_HEIGHT, xlabel="x (m)",
                        ylabel="y (m)", active_tools=["wheel_zoom"], framewise=True),
        hv.opts.Points(framewise=True), hv.opts.Segments(framewise=True),
        hv.opts.Image(framewise=True, xlabel="x (m)", ylabel="y (m)"))

    def summaries(_grown: int):
        """The worst margins over every sample so far (read again only as the file grows)."""
        t = view.times
        return hv.Overlay([hv.Curve((t, v), "time (s)", "value", label=name.replace("_", " "))
                           for name, v in view.summaries().items()
                           if name.endswith("margin_min")])

    def now(k: int):
        """The slider's time on the summaries."""
        return hv.VLine(float(view.times[sample(k)])).opts(color="black", line_dash="dashed")

    margins_over_time = (hv.DynamicMap(pn.bind(summaries, grown))
                         * hv.DynamicMap(pn.bind(now, slider))).opts(hv.opts.Overlay(
        title="worst margins over time (1 centre, 0 boundary)", responsive=True,
        height=PLOT_HEIGHT, legend_position="bottom_right", ylim=(-0.05, 1.05)))

    def series(_tick: int):
        pick = state["pick"]
        if pick is None:
            return hv.Curve([]).opts(title="nothing picked: click an agent, or search",
                                     responsive=True, height=SERIES_HEIGHT)
        kind, ident = pick
        if kind == "edge":
            e = view.edge(ident)
            return hv.Overlay([
                hv.Curve((e.t, e.error), "time (s)", "ϖ (m²)", label="ϖ = d² − Δ²"),
                hv.Curve((e.t, e.lower), "time (s)", "ϖ (m²)", label="−h̲ ϱ").opts(
                    line_dash="dashed", color="red"),
                hv.Curve((e.t, e.upper), "time (s)", "ϖ (m²)", label="h̄ ϱ").opts(
                    line_dash="dashed", color="red"),
            ]).opts(title=f"edge {ident} (agents {e.ends[0]}-{e.ends[1]}): error against its "
                    "funnel", responsive=True, height=SERIES_HEIGHT, legend_position="top_right")
        a = view.agent(ident)
        t = a.t
        phi = hv.Overlay([hv.Curve((t, a.phi[:, c]), "time (s)", "φ (m)", label=f"φ_{c + 1}")
                          for c in range(a.phi.shape[1])]).opts(
            title=f"agent {ident}: φ", responsive=True, height=SERIES_HEIGHT)
        q_label = f"q ({a.q_unit})" if a.q_unit else "q"
        s_label = f"s ({a.s_unit})" if a.s_unit else "s"
        q = hv.Overlay([hv.Curve((t, a.q[:, c]), "time (s)", q_label, label=f"q_{c + 1}")
                        for c in range(a.q.shape[1])]).opts(
            title=f"agent {ident}: generalised coordinates q", responsive=True,
            height=SERIES_HEIGHT)
        plots = [phi, q]
        if a.s.size:
            curves = []
            for c in range(a.s.shape[1]):
                curves += [hv.Curve((t, a.s[:, c]), "time (s)", s_label, label=f"s_{c + 1}"),
                           hv.Curve((t, a.rho[:, c]), "time (s)", s_label).opts(
                               color="gray", line_dash="dashed"),
                           hv.Curve((t, -a.rho[:, c]), "time (s)", s_label).opts(
                               color="gray", line_dash="dashed")]
            plots.append(hv.Overlay(curves).opts(
                title=f"agent {ident}: surfaces s against ±ϱ (dashed)", responsive=True,
                height=SERIES_HEIGHT))
        return hv.Layout(plots).cols(len(plots))

    def choose(kind: str, ident: int) -> None:
        try:
            (view.edge if kind == "edge" else view.agent)(ident)
        except Exception as exc:
            picked.object = f"**{exc}**"
            return
        state["pick"] = (kind, ident)
        picked.object = f"picked **{kind} {ident}**"
        tick.value += 1

    def on_search(event) -> None:
        pick = parse_pick(event.new or "")
        if pick is None:
            picked.object = f"**'{event.new}'**: expected 'agent N', 'edge N' or a number"
            return
        choose(*pick)

    def on_tap(x: float, y: float) -> None:
        if np.isfinite(x) and np.isfinite(y):
            choose("agent", view.nearest_agent(int(slider.value), x, y))

    def on_closest(_event) -> None:
        k = view.worst_sample()
        slider.value = k
        worst = view.worst_edge(k)
        if worst is None:
            picked.object = "**no edge funnel series recorded**"
            return
        choose("edge", worst[0])
        picked.object += f": margin {worst[1]:.4g} at t = {view.times[k]:.4g} s (the run's worst)"

    def on_slider(event) -> None:
        clock.object = f"t = {view.times[min(int(event.new), view.samples - 1)]:.4g} s"

    search.param.watch(on_search, "value")
    tap.add_subscriber(on_tap)
    closest.on_click(on_closest)
    slider.param.watch(on_slider, "value")
    clock.object = f"t = {view.times[0]:.4g} s" if view.samples else "no samples yet"

    def follow() -> None:
        if view.run.status == "running":
            n = view.refresh()
            if n - 1 > slider.end:
                slider.end = n - 1
                grown.value += 1
                header.object = f"### ppc-swarm view\n{view.describe()}"

    pn.state.add_periodic_callback(follow, period=POLL_MS)

    return pn.Column(
        header,
        pn.Row(slider, clock, search, closest),
        picked,
        pn.Row(pn.pane.HoloViews(picture, name="formation"),
               pn.pane.HoloViews(margins_over_time, sizing_mode="stretch_width",
                                 height=PLOT_HEIGHT, name="summaries"),
               sizing_mode="stretch_width"),
        pn.pane.HoloViews(pn.bind(series, tick), sizing_mode="stretch_width",
                          height=SERIES_HEIGHT, name="series"),
        tick,
        grown,
        sizing_mode="stretch_width",
    )
