"""POST /api/view3d: one batched object per distribution in the viser scene."""
from __future__ import annotations


def scene_nodes(viser_server):
    """Names of the scene nodes the server holds now (viser keeps one message per live node)."""
    return {h.name for h in viser_server.scene._handle_from_node_name.values()} if hasattr(
        viser_server.scene, "_handle_from_node_name") else None


def test_view3d_three_objectives_is_one_point_cloud(client, app, viser_server):
    r = client.post("/api/view3d", json={"agent": "fruit-tree-3-product", "state": [0, 0], "action": 1})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["ok"] is True
    handles = app.state.scene._handles
    assert body["objects"] == len(handles)
    kinds = [type(h).__name__ for h in handles]
    assert kinds.count("PointCloudHandle") == 1 and "MeshHandle" not in kinds
    assert kinds.count("LabelHandle") == 4           # three axes and a title
    cloud = next(h for h in handles if type(h).__name__ == "PointCloudHandle")
    assert cloud.points.shape[1] == 3 and 0 < cloud.points.shape[0] <= 11 ** 3


def test_view3d_two_objectives_is_one_mesh(client, app):
    r = client.post("/api/view3d", json={"agent": "dst-deadlines", "state": [0, 0], "t": 0,
                                         "utility": "dst-debt:debt=20,deadline=17.5", "action": 3})
    assert r.status_code == 200, r.text
    kinds = [type(h).__name__ for h in app.state.scene._handles]
    assert kinds.count("MeshHandle") == 1 and "PointCloudHandle" not in kinds
    mesh = next(h for h in app.state.scene._handles if type(h).__name__ == "MeshHandle")
    assert mesh.vertices.shape[0] % 8 == 0 and mesh.faces.shape[0] == mesh.vertices.shape[0] // 8 * 12


def test_view3d_bad_input(client, client_error):
    client_error(client.post("/api/view3d", json={"agent": "nope", "state": [0, 0]}), "agent", 404)
    client_error(client.post("/api/view3d", json={"agent": "dst-deadlines", "state": [0, 0], "action": 4}), "action", 422)
    client_error(client.post("/api/view3d", json={"agent": "dst-deadlines", "state": [5, 0]}), "state", 422)


def test_view3d_without_viser_is_503(settings, client_error):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings)) as c:
        client_error(c.post("/api/view3d", json={"agent": "toy-product", "state": [0]}), "view3d", 503)
