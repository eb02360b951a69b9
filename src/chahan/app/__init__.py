"""The app: the interactive loop (window, keys, HUD) and headless rendering of traces.

``session`` holds the state and keys whatever draws it; ``window`` runs it in a pyglet
window; ``video`` renders traces offscreen to MP4 or PNG frames; ``clock`` is the fixed-step
accumulator.
"""
