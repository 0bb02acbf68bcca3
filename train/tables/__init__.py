"""The tools that write a thesis table or set from run folders or a
simulation: Table 2.1's zero-shot transfer (`python -m
train.tables.transfer_table`), Table 4.1 (`python -m train.tables.guapo_table`)
and the stored rho_0 start sets of the arm tasks (`python -m
train.tables.make_start_set`). Nothing imports them.
"""
