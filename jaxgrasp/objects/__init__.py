"""Object library and scene descriptions (numpy only; trimesh and scipy for user mesh files).

The paper's five test objects from primitives (:mod:`.library`), the household development set
(:mod:`.household`), a held-out set of seeded random objects never tuned on (:mod:`.heldout`:
``heldout_0``, ``heldout_1``, ...; :func:`get_object` and ``object:NAME`` know all three), meshes of primitives for the
virtual camera (:mod:`.mesh`), users' mesh files (:mod:`.meshfile`), and scenes (:mod:`.scene`:
one object, or a seeded clutter of several with :func:`make_clutter_scene`).
"""

from .base import PRIMITIVE_KINDS, Intrinsics, ObjectModel, Primitive, TableScene
from .heldout import heldout_names, heldout_object
from .household import HOUSEHOLD, household_names
from .library import OBJECTS, development_names, development_set, get_object, object_names
from .mesh import object_mesh, primitive_mesh, scene_meshes, table_mesh
from .meshfile import object_from_mesh, read_mesh, write_mesh
from .scene import ViewConfig, clutter_names, look_at, make_clutter_scene, make_scene

__all__ = [
    "PRIMITIVE_KINDS", "Intrinsics", "ObjectModel", "Primitive", "TableScene",
    "OBJECTS", "get_object", "object_names",
    "HOUSEHOLD", "development_names", "development_set", "household_names", "heldout_names", "heldout_object",
    "object_mesh", "primitive_mesh", "scene_meshes", "table_mesh",
    "object_from_mesh", "read_mesh", "write_mesh",
    "ViewConfig", "look_at", "make_scene", "make_clutter_scene", "clutter_names",
]
