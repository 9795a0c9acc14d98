"""The Flamenco side: the job type script this add-on ships, and a job for it.

Flamenco names a job type after its script's file name with dashes for
underscores. The job written here is the body of a job submission to the
Manager's API; the Flamenco Blender add-on submits the same settings itself.
"""

import os

JOB_TYPE_SCRIPT = os.path.join(os.path.dirname(__file__), "flamenco", "curved_glass_bake_render.js")
JOB_TYPE_NAME = "curved-glass-bake-render"
JOB_FILE = "flamenco_job.json"


def job_submission(scene_name, blendfile, first, last, chunk_size, output_folder, step=1):
    """Flamenco paths are absolute: the workers resolve them, not the bundle."""
    return {
        "name": f"Curved Glass: {scene_name} frames {first}-{last}",
        "type": JOB_TYPE_NAME,
        "priority": 50,
        "submitter_platform": "linux" if os.sep == "/" else "windows",
        "settings": {
            "blendfile": blendfile,
            "frames": f"{first}-{last}",
            "chunk_size": chunk_size,
            "frame_step": step,
            "output_folder": output_folder,
        },
        "metadata": {},
    }


def next_steps(folder):
    script = os.path.basename(JOB_TYPE_SCRIPT)
    return (f"Copy {folder}/{script} into the scripts folder next to flamenco-manager and restart the "
            f"Manager; then submit {folder}/{JOB_FILE} to the Manager's /api/v3/jobs, or pick "
            "'Curved Glass: Bake and Render' in Blender's Flamenco add-on")
