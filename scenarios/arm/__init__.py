"""Robot-agnostic pieces of the arm scenarios: the kinematic tree read from a URDF
(:mod:`.chain`), sphere models fitted to collision hulls (:mod:`.spheres`) and the compiled,
conservative collision kernel over chain, spheres and boxes (:mod:`.collision`). A scenario
gets the fast collision path by declaring its links, tool parts, obstacles and self pairs."""
