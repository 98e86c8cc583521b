"""The learned methods by name, each as its split of the robot into actors (no torch here:
the ``decentral train`` command lists them in its help).

* ``sarl``          one actor on the global observation drives base and arm;
* ``marl-global``   a base actor and an arm actor, each on the global observation;
* ``marl-partial``  a base actor and an arm actor, each on its local observation set.
"""

from __future__ import annotations

from decentral.registry import Registry

#: an algorithm's actors, each as (agents it drives, observation set)
ActorSplit = tuple[tuple[tuple[str, ...], str], ...]
#: algorithm -> its actors
ALGORITHMS: Registry[ActorSplit] = Registry("algorithm")
ALGORITHMS.register("sarl", ((("base", "arm"), "global"),))
ALGORITHMS.register("marl-global", ((("base",), "global"), (("arm",), "global")))
ALGORITHMS.register("marl-partial", ((("base",), "local"), (("arm",), "local")))
#: the actor splits by algorithm (the registry's live dict)
ACTOR_SPLITS: dict[str, ActorSplit] = ALGORITHMS.registered

__all__ = ["ACTOR_SPLITS", "ALGORITHMS", "ActorSplit"]
