# A task library of one's own (`primlafd --tasks-file FILE ...`). It inherits the package's
# `defaults:` (config/tasks.yaml: clearance, depth, success tolerance, peg length, nominal hole
# pose); a `defaults:` here or a task's own fields override them key by key.
tasks:
  pentagon:
    description: a regular pentagon, 28 mm across corners, 1 mm clearance
    peg: {generator: regular_polygon, sides: 5, circumradius: 0.014}
  square_tight:
    description: a 25 mm square with half the printed pairs' clearance
    peg: {generator: rectangle, width: 0.025, height: 0.025}
    clearance: 0.0005
