"""One render job on the server, driven without bpy (so it may run on a thread): upload the missing
files, submit, follow the events, fetch the images. What happens is handed to `post(kind, payload)`."""
import threading
import time

# Partial images are fetched at most this often (an EXR of the film per fetch).
PARTIAL_INTERVAL = 0.5


class JobRunner:
    """kinds posted: "status" (text), "submitted" (job id), "progress" (event data), "image" ((exr bytes,
    spp), partial), "done" ((final data, exr bytes)), "failed" / "cancelled" (final data), "error"
    (the exception: LucentError, ServerUnreachable, AssetError, OSError)."""

    def __init__(self, client, scene, folder, priority, post, partial_images):
        self.client = client
        self.scene = scene
        self.folder = folder
        self.priority = priority
        self.post = post
        self.partial_images = partial_images
        self.job_id = None
        self.image_consumed = threading.Event()  # the main thread has shown the last partial image
        self.image_consumed.set()
        self._cancel = threading.Event()

    def cancel(self):
        """Asks the server to cancel (from any thread; the job then ends with a "cancelled" event)."""
        self._cancel.set()
        if self.job_id:
            threading.Thread(target=self._send_cancel, daemon=True).start()

    def _send_cancel(self):
        try:
            self.client.cancel(self.job_id)
        except Exception:  # the stream reports how the job ended, or that the server went away
            pass

    def run(self):
        try:
            self._run()
        except Exception as e:
            self.post("error", e)

    def _run(self):
        def uploading(done, total):
            self.post("status", f"Uploading {done / 2**20:.1f} / {total / 2**20:.1f} MiB")

        self.post("status", "Sending the scene")
        job = self.client.submit(self.scene, root=self.folder, priority=self.priority, progress=uploading)
        self.job_id = job
        self.post("submitted", job)
        if self._cancel.is_set():
            self._send_cancel()
        last_fetch = 0.0
        for event, data in self.client.events(job):
            if event == "progress":
                self.post("progress", data)
            elif event == "image":
                if (self.partial_images and self.image_consumed.is_set()
                        and time.monotonic() - last_fetch >= PARTIAL_INTERVAL):
                    last_fetch = time.monotonic()
                    exr, spp = self.client.image(job, "exr")
                    self.image_consumed.clear()
                    self.post("image", (exr, spp))
            elif event == "done":
                exr, _ = self.client.image(job, "exr")
                self.post("done", (data, exr))
                return
            else:
                self.post(event, data)
                return
