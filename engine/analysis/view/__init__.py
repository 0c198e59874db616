"""A browser viewer for run files of any size (`ppc-swarm view`; the `view` extra).

`data` reads what the page shows, chunk by chunk, read-only; `app` lays the page out with
panel and holoviews (datashader above a few thousand agents); `serve` starts the bokeh
server on 127.0.0.1.
"""
