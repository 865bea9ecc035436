"""Meshes generated in code (trimesh): butterflies per species, flowers of several kinds, the ground.

Butterfly parts are built in their own frames so that the kernels' angles apply directly (kernels/flight.py):
body frame x forward, y left, z up, origin at the centre of mass; each side's wings in their rest frame with the
root at the origin, the leading edge along the span axis (+y left wing, -y right wing) and the chord towards -x,
so that flapping is a rotation about x and feathering a rotation about the span (leading-edge) axis. A side's
forewing and hindwing are one part (they beat together), outlined per species and painted into a texture
(veins, bands, margins, spots, tails); wings are double-sided (every face twice, opposite windings). The far
level is vertex-coloured (the kernels of kernels/splat.py and the merged far level read vertex colours).

Vertex colours' alpha is the shaders' tag (shaders/common.glsl): butterfly parts, plants that sway, and
everything rigid. Plants and the meadow's scenery (trees, rocks, grass tufts, the grass texture) are here too.

Modules: :mod:`.butterflies`, :mod:`.flowers`, :mod:`.scenery`; :mod:`.common` holds the tags and helpers
they share.
"""
