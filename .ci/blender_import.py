"""Opens the committed models in Blender (its glTF importer, through the `bpy` module) and
checks what it built: for each file an armature with the skin's bones, a mesh bound to it whose
every vertex is weighted (weights summing to 1) to those bones, and the clips as actions.

Usage: PYTHONPATH=<where bpy is> python3 .ci/blender_import.py
"""
import bpy

MODELS = {
    # file: (bones, clips)
    "assets/character.glb": (21, {"idle", "walk"}),
    "assets/arm.glb": (8, set()),
}

for path, (bones, clips) in MODELS.items():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=path) == {"FINISHED"}, path
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert len(armatures) == 1, (path, armatures)
    armature = armatures[0]
    names = {b.name for b in armature.data.bones}
    assert len(names) == bones, (path, sorted(names))
    # The importer adds a bone-shape icosphere of its own; the model's mesh is the skinned one.
    skinned = [
        o
        for o in bpy.data.objects
        if o.type == "MESH"
        and any(m.type == "ARMATURE" and m.object == armature for m in o.modifiers)
    ]
    assert len(skinned) == 1, (path, [o.name for o in bpy.data.objects])
    mesh = skinned[0]
    groups = {g.name for g in mesh.vertex_groups}
    assert groups <= names, (path, groups - names)
    sums = [sum(g.weight for g in v.groups) for v in mesh.data.vertices]
    assert sums and all(abs(s - 1.0) < 1e-3 for s in sums), (path, min(sums), max(sums))
    actions = {a.name for a in bpy.data.actions}
    assert actions == clips, (path, actions)
    print(
        f"{path}: opens in Blender {bpy.app.version_string}: {len(names)} bones, "
        f"{len(sums)} weighted vertices, clips {sorted(actions)}"
    )
