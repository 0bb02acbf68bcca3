"""What draws figures: the families' plots, learning curves, and the figure
tools (`python -m train pictures`, `python -m train.plots.skill_exploration`,
`python -m train.plots.self_play_illustration`).

Every module here draws off screen: the Agg backend is chosen once, here,
before any of them imports pyplot (there is no display on training
machines).
"""

import matplotlib

matplotlib.use('Agg')
