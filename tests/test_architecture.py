"""The package layering of docs/architecture.md holds: every import between fwbc's packages
(lazy ones included: grimp reads every import statement) goes down the flow, so there is no cycle."""

import grimp

# lower number = lower in the flow; a package may import only packages with a lower number
LAYERS = {
    "robot": 0,
    "data": 1,
    "control": 2,
    "interaction": 2,
    "sim": 3,
    "estimation": 3,
    "teleop": 4,
    "compensation": 5,
    "policy": 5,
    "runtime": 6,
    "eval": 7,
    "cli": 8,
}


def test_imports_run_down_the_flow_only():
    graph = grimp.build_graph("fwbc", include_external_packages=False)
    packages = {m.split(".")[1] for m in graph.modules if m.count(".") >= 1}
    assert packages == set(LAYERS), f"a package is missing from the layer table: {packages ^ set(LAYERS)}"
    upward = []
    for a in packages:
        for b in packages:
            if a == b or LAYERS[b] < LAYERS[a]:
                continue
            if graph.direct_import_exists(importer=f"fwbc.{a}", imported=f"fwbc.{b}", as_packages=True):
                chains = graph.find_shortest_chains(importer=f"fwbc.{a}", imported=f"fwbc.{b}", as_packages=True)
                upward.append(f"{a} → {b}: {sorted(chains)[:2]}")
    assert not upward, "imports against the flow:\n" + "\n".join(upward)
