"""Batched Warp simulation of low-clearance assembly (thesis section 3.2).

A fixed *passive* part and a free *active* part per world; the active part is steered by a wrench
``f_h`` in zero gravity with strong velocity damping (eq. 3.7) and touches the passive part through
compliant spring-damper contact with Coulomb friction (eq. 3.2-3.6).
"""
