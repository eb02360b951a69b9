"""The proposed model: heightfield + particle lumps (SPEC 4, thesis 3).

``state`` holds its parameters and state (one table per kind of body), ``stages`` its steps,
``bodies`` what is added and read, ``resume`` its state as arrays; the model itself is
:class:`chahan.models.ProposedModel`.
"""

from chahan.hybrid.state import HybridParams, HybridState, lump_offsets

__all__ = ["HybridParams", "HybridState", "lump_offsets"]
