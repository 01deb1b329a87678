"""The quadruped family (000): Solo12 / Go2 plants, force-QP stand and crawl, MPC trot.

What a user's quadruped controller is built with and stepped with
(:mod:`sims.quadruped.setup`): :class:`QuadrupedSetup`, the references
:class:`BodyFootReference` (stand, push, crawl) and :class:`TrotReference` (trot), and the
sensor names :data:`FOOT_FORCE`, :data:`FOOT_CONTACT`.
"""

from sims.quadruped.gait import BodyFootReference
from sims.quadruped.setup import FOOT_CONTACT, FOOT_FORCE, QuadrupedSetup
from sims.quadruped.trot_gait import TrotReference

__all__ = ["FOOT_CONTACT", "FOOT_FORCE", "BodyFootReference", "QuadrupedSetup", "TrotReference"]
