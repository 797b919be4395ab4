"""docs/benchmarks.md is the rendering of the benchmark scripts' stored JSON: a figure there
cannot drift from what a script printed."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("render", ROOT / "benchmarks" / "render.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _render():
    return _module().render()


def test_the_benchmark_page_is_the_rendering_of_the_stored_results():
    assert (ROOT / "docs" / "benchmarks.md").read_text() == _render(), \
        "docs/benchmarks.md is stale: run python benchmarks/render.py"


def test_the_system_pages_generated_tables_are_the_rendering_of_the_stored_results():
    """The compass gait's impact table, spread and campaign throughput; the cart-pendulum's
    chapter-4 study."""
    module = _module()
    for page, blocks in module.PAGE_BLOCKS.items():
        text = page.read_text()
        assert text == module.system_page(text, blocks), \
            f"{page.name}'s generated tables are stale: run python benchmarks/render.py"
