"""The experiments built on the model: one view-estimation run and its triangle test (Sec. III-B), the baselines,
the placements and readings swept (Figs. 5-8), the visibility reading of footnote 3, the objective's landscape and
the error budget, the rules that chose the default reading, recognition and imitation, and the convergence study."""
