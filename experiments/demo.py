"""The main job: for now, the maps and reference paths of the paper's set-ups (see README)."""
from show_maps import main

if __name__ == "__main__":
    main()
