"""Obstacle geometry: the shapes a scene names as closed meshes (:mod:`.shapes`,
:mod:`.heightfield`), the engine side's one Open3D builder and its queries (:mod:`.world`), and
the scene checks that need geometry (:mod:`.validate`). Open3D is imported only through
:mod:`._open3d`."""
