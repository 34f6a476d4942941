"""Point clouds with ground truth: samples of triangle meshes and their sharp edges.

Every sample carries its exact (Euclidean) distance to the nearest sharp edge
of the mesh, so feature masks and distance functions can be scored.  A sharp
edge is one whose two faces' normals differ by more than ``angle`` degrees, an
open boundary edge, or a non-manifold edge.

One namespace over three modules: :mod:`~fastfeat.datasets.meshes` (reading meshes, their sharp
edges, distances to them), :mod:`~fastfeat.datasets.sampling` (:func:`sample_mesh` and the noise
models) and :mod:`~fastfeat.datasets.shapes` (generated CAD parts).
"""
from fastfeat.datasets.meshes import (cut_open, distance_to_segments, edge_angles, face_normals, load_mesh,
                                      mean_spacing, sharp_edges)
from fastfeat.datasets.sampling import (NOISE_DISTRIBUTIONS, NOISE_MODELS, SAMPLINGS, SCANLINE_RATIO, WAVY_WAVES,
                                        Sample, sample_mesh)
from fastfeat.datasets.shapes import (GENERATED, box_cylinder_mesh, convex_polyhedron_mesh, cube_mesh, generated_mesh,
                                      lathe_mesh, prism_mesh, torus_mesh)

__all__ = ["Sample", "sample_mesh", "load_mesh", "face_normals", "sharp_edges", "edge_angles", "distance_to_segments",
           "mean_spacing", "cut_open", "cube_mesh", "box_cylinder_mesh", "torus_mesh", "convex_polyhedron_mesh",
           "lathe_mesh", "prism_mesh", "generated_mesh", "GENERATED", "NOISE_MODELS", "NOISE_DISTRIBUTIONS",
           "SAMPLINGS", "SCANLINE_RATIO", "WAVY_WAVES"]
