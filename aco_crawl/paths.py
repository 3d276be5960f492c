"""Where the package's data lives: config/ of a colcon install or of the source tree."""
from pathlib import Path

PACKAGE = 'aco_crawl'
_SOURCE_CONFIG = Path(__file__).resolve().parent.parent / 'config'


def config_dir() -> Path:
    """Return the config/ folder: share/aco_crawl/config when installed, else the source tree's."""
    if _SOURCE_CONFIG.is_dir():
        return _SOURCE_CONFIG
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except (ImportError, LookupError):
        return _SOURCE_CONFIG


def board_path(name: str) -> Path:
    """Return a board shipped in config/boards, by file name (``board8.txt``) or stem (``board8``)."""
    boards = config_dir() / 'boards'
    for candidate in (boards / name, boards / f'{name}.txt'):
        if candidate.is_file():
            return candidate
    return boards / name
