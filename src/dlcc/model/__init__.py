"""Robot model: chain description, kinematics, rigid and elastic dynamics (CasADi SX)."""

from dlcc.model.chain import Body, Chain, ChainJoint, chain_from_dh
from dlcc.model.dynamics import Model, build_model, model_from_robot

__all__ = ["Body", "Chain", "ChainJoint", "Model", "build_model", "chain_from_dh", "model_from_robot"]
