"""What a gait is judged and shown by after a run: the report, pictures and videos, robustness over
fresh worlds, the Fig. 5 identification, playback on real hardware."""
