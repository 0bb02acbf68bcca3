"""One-line bugs in the thesis's methods, and the default tests that must
catch each (tests/mutation/run.py applies them one at a time).

A mutant's `original` must occur exactly once in its file; `replacement`
takes its place. `tests` are pytest node ids, run with `-n 0 -x`.
"""

from __future__ import annotations

from typing import NamedTuple


class Mutant(NamedTuple):
  name: str
  method: str  # the thesis method (or optimiser) it breaks
  path: str
  original: str
  replacement: str
  tests: tuple[str, ...]


_POLICY = 'tests/test_algorithms_policy.py::'
_CURRICULA = 'tests/test_algorithms_curricula.py::'
_METHODS = 'tests/test_algorithms_methods.py::'

MUTANTS = (
    # -- PPO, TRPO, GAE (every method trains with one of them) ------------
    Mutant('ppo_clip_removed', 'PPO', 'mjx_scales/ppo.py',
           'clipped = jp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)',
           'clipped = ratio',
           (_POLICY + 'test_ppo_objective_clips_both_signs_of_the_advantage',)),
    Mutant('ppo_min_to_max', 'PPO', 'mjx_scales/ppo.py',
           'objective = jp.minimum(', 'objective = jp.maximum(',
           (_POLICY + 'test_ppo_objective_clips_both_signs_of_the_advantage',)),
    Mutant('trpo_no_kl_check', 'TRPO', 'mjx_scales/trpo.py',
           'ok = ((mean_kl(candidate) <= config.max_kl)',
           'ok = ((mean_kl(candidate) <= jp.inf)',
           (_POLICY + 'test_trpo_steps_along_the_natural_gradient_inside_the_'
            'trust_region',)),
    Mutant('trpo_plain_gradient', 'TRPO', 'mjx_scales/trpo.py',
           'direction = conjugate_gradient(fisher_vector, grad, '
           'config.cg_iterations)',
           'direction = grad',
           (_POLICY + 'test_trpo_steps_along_the_natural_gradient_inside_the_'
            'trust_region',)),
    Mutant('gae_lambda_dropped', 'GAE', 'mjx_scales/gae.py',
           'adv = delta + gamma * lam * (1.0 - done) * adv_next',
           'adv = delta + gamma * (1.0 - done) * adv_next',
           (_POLICY + 'test_gae_is_the_discounted_sum_of_td_errors_within_'
            'each_episode',)),
    Mutant('gae_bootstraps_through_termination', 'GAE', 'mjx_scales/gae.py',
           'next_values = next_values * (1.0 - dones)',
           'next_values = next_values',
           (_POLICY + 'test_gae_is_the_discounted_sum_of_td_errors_within_'
            'each_episode',)),
    # -- Goal GAN (ch. 3.4) -----------------------------------------------
    Mutant('goal_gan_flipped_labels', 'Goal GAN',
           'mjx_scales/curricula/goal_gan.py',
           'lsgan.train_gan(state.gan, key, goals, y, gan_iterations)',
           'lsgan.train_gan(state.gan, key, goals, 1 - y, gan_iterations)',
           (_CURRICULA + 'test_goal_gan_discriminator_learns_to_prefer_the_'
            'goid_region',)),
    Mutant('lsgan_generator_target_ignored', 'Goal GAN',
           'mjx_scales/curricula/lsgan.py',
           'return jnp.mean((d_fake - c) ** 2)',
           'return jnp.mean(d_fake ** 2)',
           (_CURRICULA + 'test_lsgan_generator_loss_is_pulled_towards_c',)),
    Mutant('lsgan_generator_target_not_passed', 'Goal GAN',
           'mjx_scales/curricula/lsgan.py',
           'return generator_loss_from_scores(d_fake, config.c)',
           'return generator_loss_from_scores(d_fake)',
           (_CURRICULA + 'test_lsgan_generator_loss_is_pulled_towards_c',)),
    Mutant('lsgan_negatives_pulled_to_b', 'Goal GAN',
           'mjx_scales/curricula/lsgan.py',
           '(1 - labels) * (d_data - a) ** 2',
           '(1 - labels) * (d_data - b) ** 2',
           (_CURRICULA + 'test_goal_gan_discriminator_learns_to_prefer_the_'
            'goid_region',)),
    Mutant('goid_lower_bound_open', 'Goal GAN',
           'mjx_scales/curricula/labels.py',
           '((returns >= r_min) & (returns <= r_max))',
           '((returns > r_min) & (returns <= r_max))',
           (_CURRICULA + 'test_goid_labels_include_both_bounds',)),
    Mutant('goid_upper_bound_open', 'Goal GAN',
           'mjx_scales/curricula/labels.py',
           '((returns >= r_min) & (returns <= r_max))',
           '((returns >= r_min) & (returns < r_max))',
           (_CURRICULA + 'test_goid_labels_include_both_bounds',)),
    Mutant('learning_progress_before_from_first_iteration', 'Goal GAN',
           'mjx_scales/curriculum_training.py',
           'before_mask = (order == first) & tried',
           'before_mask = (order == 0) & tried',
           ('tests/test_goal_gan_training.py::test_learning_progress_compares_'
            'each_goal_with_its_own_first_try',)),
    Mutant('learning_progress_after_from_first_iteration', 'Goal GAN',
           'mjx_scales/curriculum_training.py',
           'after_mask = order > first', 'after_mask = order > 0',
           ('tests/test_goal_gan_training.py::test_learning_progress_compares_'
            'each_goal_with_its_own_first_try',)),
    # -- Reverse curriculum, Brownian starts (ch. 3.6) --------------------
    Mutant('brownian_no_replayed_starts', 'reverse curriculum',
           'mjx_scales/curricula/brownian.py',
           'return jnp.concatenate([new, old]), state',
           'return jnp.concatenate([new, new[:num_old]]), state',
           (_CURRICULA + 'test_brownian_propose_appends_replayed_old_starts',)),
    Mutant('brownian_selects_every_start', 'reverse curriculum',
           'mjx_scales/curricula/brownian.py',
           "keep = is_good if select == 'good' else",
           "keep = jnp.ones(returns.shape, bool) if select == 'good' else",
           ('tests/test_reverse_curriculum.py::test_select_good_starts_seed_'
            'the_next_expansion_and_fill_the_replay',)),
    # -- SAGG-RIAC (the Goal GAN chapter's baseline) ----------------------
    Mutant('sagg_split_ignores_interest_gap', 'Goal GAN (SAGG-RIAC)',
           'mjx_scales/curricula/sagg_riac.py',
           'best = jnp.argmax(balance * gap + 1e-6 * balance)',
           'best = jnp.argmax(balance)',
           (_CURRICULA + 'test_sagg_riac_cuts_where_the_interest_differs_'
            'most',)),
    Mutant('sagg_regions_by_inverse_interest', 'Goal GAN (SAGG-RIAC)',
           'mjx_scales/curricula/sagg_riac.py',
           'logits = jnp.where(interests > 0, jnp.log(',
           'logits = jnp.where(interests > 0, -jnp.log(',
           (_CURRICULA + 'test_sagg_riac_draws_regions_in_proportion_to_their_'
            'interest',)),
    # -- SNN4HRL (ch. 2.4) ------------------------------------------------
    Mutant('snn_mi_bonus_dropped', 'SNN4HRL', 'mjx_scales/skill_training.py',
           'reward=traj.reward + config.mi_bonus * log_post)',
           'reward=traj.reward)',
           (_METHODS + 'test_the_skill_reward_adds_alpha_log_posterior_from_'
            'cell_counts',)),
    Mutant('snn_posterior_over_all_cells', 'SNN4HRL', 'mjx_scales/skills.py',
           'total = jp.sum(counts[cells], -1)',
           'total = jp.sum(counts[:, latent], 0)',
           (_METHODS + 'test_the_skill_reward_adds_alpha_log_posterior_from_'
            'cell_counts',)),
    # -- HiPPO (ch. 2.6) --------------------------------------------------
    Mutant('hippo_p_max_never_drawn', 'HiPPO', 'mjx_scales/hippo.py',
           'config.p_max + 1)', 'config.p_max)',
           (_METHODS + 'test_hippo_commitments_are_uniform_on_p_min_to_'
            'p_max',)),
    Mutant('hippo_fixed_commitment', 'HiPPO', 'mjx_scales/hippo.py',
           'left = jp.where(decide, period, left)',
           'left = jp.where(decide, config.p_max, left)',
           (_METHODS + 'test_hippo_commitments_are_uniform_on_p_min_to_'
            'p_max',)),
    Mutant('hippo_skill_switches_every_step', 'HiPPO', 'mjx_scales/hippo.py',
           'latent = jp.where(decide, chosen.astype(jp.int32), latent)',
           'latent = chosen.astype(jp.int32)',
           (_METHODS + 'test_hippo_commitments_are_uniform_on_p_min_to_'
            'p_max',)),
    Mutant('hippo_exact_likelihood_as_max', 'HiPPO', 'mjx_scales/hippo.py',
           'exact = jp.where(starts > 0, jax.nn.logsumexp(joint, -1), 0.0)',
           'exact = jp.where(starts > 0, jp.max(joint, -1), 0.0)',
           ('tests/test_hippo.py::test_lemma1_likelihoods_match_the_rollout_'
            'and_a_sum_over_segments',)),
    Mutant('hippo_manager_scored_every_step', 'HiPPO', 'mjx_scales/hippo.py',
           'joint = total((lp_h * decision).T)',
           'joint = total((lp_h * valid).T)',
           ('tests/test_hippo.py::test_lemma1_likelihoods_match_the_rollout_'
            'and_a_sum_over_segments',)),
    # -- goalGAIL and HER (ch. 4) -----------------------------------------
    Mutant('gail_shaping_dropped', 'goalGAIL', 'mjx_scales/her_training.py',
           'return (1.0 - gail_weight) * reward + gail_weight * log_d',
           'return reward',
           (_METHODS + 'test_goalgail_reward_is_one_minus_delta_r_plus_delta_'
            'log_d',)),
    Mutant('her_future_never_the_last_step', 'goalGAIL', 'mjx_scales/replay.py',
           '* (length - step)).astype(jp.int32)',
           '* (length - step - 1)).astype(jp.int32)',
           (_METHODS + 'test_her_future_goal_is_uniform_over_the_rest_of_the_'
            'episode',)),
    Mutant('her_future_from_the_whole_episode', 'goalGAIL',
           'mjx_scales/replay.py',
           'future = step + jp.floor(', 'future = 0 * step + jp.floor(',
           (_METHODS + 'test_her_future_goal_is_uniform_over_the_rest_of_the_'
            'episode',)),
    Mutant('her_relabel_coin_flipped', 'goalGAIL', 'mjx_scales/replay.py',
           '(batch_size,)) < future_p', '(batch_size,)) > future_p',
           (_METHODS + 'test_her_future_goal_is_uniform_over_the_rest_of_the_'
            'episode',)),
    # -- GUAPO (ch. 4.6) and its SAC learner ------------------------------
    Mutant('guapo_model_based_everywhere', 'GUAPO', 'mjx_scales/guapo.py',
           'action = jp.where(inside[:, None], rl_action,',
           'action = jp.where(False, rl_action,',
           (_METHODS + 'test_guapo_acts_with_rl_inside_the_estimated_region_'
            'only',)),
    Mutant('guapo_estimate_kept_after_localising', 'GUAPO',
           'mjx_scales/guapo.py',
           'estimate = jp.where(located, belief.located, estimate)',
           'estimate = estimate',
           (_METHODS + 'test_a_located_goal_collapses_the_region_to_its_own',)),
    Mutant('guapo_uncertainty_kept_after_localising', 'GUAPO',
           'mjx_scales/guapo.py',
           'std = jp.where(located, 0.0, std)', 'std = std',
           (_METHODS + 'test_a_located_goal_collapses_the_region_to_its_own',)),
    Mutant('guapo_region_height_ignored', 'GUAPO', 'mjx_scales/guapo.py',
           'return ((horizontal <= region.radius) & (dz <= region.height)',
           'return ((horizontal <= region.radius) & (dz <= 1e9)',
           (_METHODS + 'test_guapo_acts_with_rl_inside_the_estimated_region_'
            'only',)),
    Mutant('sac_target_without_entropy', 'GUAPO (SAC)', 'mjx_scales/sac.py',
           'soft = next_q - jp.exp(params.log_temperature) * next_log_prob',
           'soft = next_q',
           (_POLICY + 'test_sac_targets_subtract_the_temperature_times_log_'
            'pi',)),
    Mutant('sac_actor_without_entropy', 'GUAPO (SAC)', 'mjx_scales/sac.py',
           'loss = jp.mean(jp.exp(log_temperature) * log_prob - q)',
           'loss = jp.mean(-q)',
           (_POLICY + 'test_sac_actor_loss_rewards_entropy_by_the_'
            'temperature',)),
)
