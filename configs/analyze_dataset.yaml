# Figures of a demonstration dataset (thesis section 3.2.4, Fig. 3.8-3.12, 5.1, 5.2): scripts/analyze_dataset.py
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
dataset: ???           # path to the HDF5 file (also accepted as the first positional argument)
mask: null             # analyse only a filter key, e.g. train or q0_q1
max_distance: 0.04     # [m] truncate beyond this distance to the goal (thesis: 40 mm, free motion)
band_bins: 180         # distance bins of the band plot and the 2-D histograms (Fig. 3.9, 3.11)
variance_bins: 40      # distance bins of the variance plot (Fig. 3.10)
value_bins: 60         # ordinate bins of the 2-D histograms (Fig. 3.11: 180 x 60)
overlay_demo: 0        # index of the demonstration drawn over the band plot
same_start: 5          # demonstrations shown over time (Fig. 3.12)
max_traces: 100        # demonstrations drawn in the xyz traces (Fig. 3.8a)
trend_window: 25       # running mean of duration over order of creation (Fig. 5.2)
modes_queries: 400     # situations tested for two separated f_h modes among neighbouring demos (0: skip)
modes_neighbours: 40   # other demonstrations per situation (warp_assembly/demos/modes.py)

hydra:
  run:
    dir: outputs/analyze_dataset/${now:%Y-%m-%d_%H-%M-%S}
