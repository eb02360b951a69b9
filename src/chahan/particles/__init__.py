"""chahan.particles: rigid bodies of equal spheres with DEM contacts (SPEC §3).

The engine of thesis §2.2 (Tanaka, Sakai & Koshizuka 2007): bodies of equal
spheres, a uniform contact grid, the penalty contact model with a shear spring
per contact (Cundall & Strack 1979), and time integration. See docs/particles.md.
"""

from .world import ParticleParams, ParticleState, World, check_dt, safe_dt

__all__ = ["World", "ParticleParams", "ParticleState", "safe_dt", "check_dt"]
