"""The proposed model: heightfield + particle lumps (SPEC 4, thesis 3)."""

from chahan.hybrid.model import HybridModel

__all__ = ["HybridModel"]
