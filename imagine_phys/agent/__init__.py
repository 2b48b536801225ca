"""The IMAGINE agent's learning core: MA/FA actor-critic, HER-DDPG updates, episode replay, HER, goal memory.

Modules (each owns one thing): ``networks`` (actors, critics, sub-state gather), ``ddpg`` (one update as a
function, Polyak targets, exploration), ``replay`` (episode ring with a per-goal index), ``her`` (reward-guided
hindsight relabelling with pluggable scorers), ``goals`` (known/imagined goals and the episode goal sampler).
"""
