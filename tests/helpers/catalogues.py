"""Small object catalogues (tactile_sim's catalogue YAML) for tests that need a few classes."""

THREE_CLASSES = '''format: tactile_sim.catalogue
version: 1
classes:
  - {name: cracker_box, box: {size: [0.158, 0.060, 0.006], sphere_radius: 0.0015}}
  - {name: racquetball, ball: {radius: 0.0285}}
  - {name: gravy_can, can: {diameter: 0.0873, height: 0.0460, sphere_radius: 0.005}}
'''
