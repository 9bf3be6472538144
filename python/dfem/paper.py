"""The reference study's numbers, in one place, with their source.

Miklavčič, Sánchez, Wright, Quillen & Askari, *Sub-surface granular dynamics in
the context of oblique, low-velocity impacts into angular granular media*
(``shared/paper/000_3743a84830ca5f75.txt``). SI units.
"""

# Table 1: material properties.
GRAIN_DENSITY = 2600.0  # kg/m^3
GRAIN_YOUNGS_MODULUS = 7.0e9  # Pa
GRAIN_POISSON_RATIO = 0.2
DISK_DENSITY = 2500.0  # kg/m^3
DISK_YOUNGS_MODULUS = 4.5e9  # Pa
DISK_POISSON_RATIO = 0.2

# Section 2: geometry and contact.
GRAIN_LEG = 3.0e-3  # m, legs of the right-triangle grain
PROJECTILE_DIAMETER = 16.15e-3  # m, the marble of Wright et al. (2020)
PROJECTILE_QUADS = 32  # CPE4R elements in the disk
BED_WIDTH = 0.32  # m ("approximately 0.32 m long")
BED_DEPTH = 0.16  # m ("0.16 m deep")
FRICTION = 0.84  # between all grains and the impactor (coarse gravel, Wright 2021)
GRAVITY = 9.81  # m/s^2
START_HEIGHT = 0.022  # m, projectile start "about 2.2 cm above the bed"
LAUNCH_DURATION = 1.0e-3  # s, the "one millisecond impulse"
# Every shot leaves from one start (its site moves with the angle, about START_HEIGHT / tan(angle)
# downrange: 0.8 to 6.0 cm over 70 to 20 deg). The paper does not give its x: dfem's choice, as a
# fraction of the bin's width, puts those sites about the middle of the bin (0.13 m of 0.32 m).
START_X_FRACTION = 0.40625

# Table 2 (the shake applied during settling) lives in the engine only:
# dfem-core load::paper_shake_schedule, read from Python by dfem.scene.shake_rows.

# Section 3.2.2: the plate push that calibrates the skin zone's strain threshold.
PLATE_WIDTH = 0.05  # m, "a 5 cm horizontal rigid plate"
PLATE_PUSH_RATE = 2.5e-4  # m/s, "a slow rate of 0.25 mm/s"
PLATE_PUSH_DISTANCE = 0.01  # m, "for 1 cm"
YIELD_STRAIN = 3.0e-4  # the von Mises distortion the paper measured at yield on its own model
