"""Episodes to Rerun: names, the scene, the pipe to the writer process, the writer, the training logger and the viewer server.

Importing this package imports nothing of Rerun: ``names`` and ``wire`` never do, so training
pays for Rerun only when it logs.
"""
