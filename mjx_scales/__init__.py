"""mjx_scales: networks, policy optimisers, rollouts, curricula, hierarchy and imitation.

Every component is a pure function of pytrees; import the pieces you need:
`mjx_scales.rollout`, `mjx_scales.ppo`, `mjx_scales.trpo`,
`mjx_scales.curriculum_training`, `mjx_scales.curricula`; `mjx_scales.sweep` to
vmap seeds as the launcher does.
"""

__version__ = '0.1.0'
