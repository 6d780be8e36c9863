"""`bpy.ops.lucent.render()`: export, upload, submit, follow, put the image into "Lucent Result".

In the UI the operator is modal (the job runs on a thread; progress in the status bar, Esc cancels, the
partial image updates an Image Editor); in background mode (`blender -b`) and from `execute` it blocks
until the job ends. Every failure is reported through `self.report` in words, never as a traceback.
"""
import os
import queue
import shutil
import tempfile
import threading
import traceback

import bpy

from . import export, job, messages, result, settings


def _debug():
    return bpy.app.debug or bpy.app.debug_python


class LUCENT_OT_render(bpy.types.Operator):
    """Render the scene on the Lucent server"""

    bl_idname = "lucent.render"
    bl_label = "Render on Lucent"
    bl_options = {"REGISTER"}

    export_folder: bpy.props.StringProperty(
        name="Export folder", subtype="DIR_PATH", default="", options={"SKIP_SAVE"},
        description="Keep the exported scene (scene.json, scene.gltf and its files) in this folder instead "
                    "of a temporary one; `lucent render FOLDER/scene.json` renders it locally")

    _running = False  # one job at a time per Blender session

    # -- shared steps -------------------------------------------------------------------------------
    def _prepare(self, context):
        """Exports the scene; returns True when there is something to submit."""
        self.server, token = settings.preferences(context)
        self.film = export.film_size(context.scene)
        self.keep = bool(self.export_folder)
        self.folder = bpy.path.abspath(self.export_folder) if self.keep else tempfile.mkdtemp(prefix="lucent-")
        self.final_state = None
        self.job_id = None
        try:
            client_module = settings.lucent_client()
            self.client = client_module.Client(self.server, token=token, timeout=30)
            self.scene_doc, warnings = export.export_scene(context, self.folder)
        except export.ExportError as e:
            self.report({"ERROR"}, str(e))
            return False
        except Exception as e:
            self._unexpected(e)
            return False
        for w in warnings:
            self.report({"WARNING"}, w)
        return True

    def _runner(self, context, post, partial_images):
        return job.JobRunner(self.client, self.scene_doc, self.folder, context.scene.lucent.priority, post,
                             partial_images)

    def _unexpected(self, e):
        if _debug():
            traceback.print_exc()
        self.report({"ERROR"}, f"Lucent: unexpected error ({type(e).__name__}: {e})")

    def _handle(self, context, kind, payload):
        """One message of the runner, on the main thread. Returns True when the job is over."""
        if kind == "status":
            self._status(context, payload)
        elif kind == "submitted":
            self.job_id = payload
            self._status(context, f"Job {payload} queued")
        elif kind == "progress":
            p = payload.get("progress") or {}
            spp, target = p.get("spp", 0), p.get("target_spp", 0)
            eta = p.get("eta_seconds")
            text = f"Lucent {payload.get('state', '')}: {spp}/{target} samples"
            if isinstance(eta, (int, float)):
                text += f", {eta:.0f} s left"
            self._status(context, text)
            self._progress(context, p.get("fraction"))
        elif kind == "image":
            exr, spp = payload
            try:
                img = result.result_image(*self.film)
                result.load_exr(img, exr, self.folder)
                result.redraw(context)
            finally:
                self.runner.image_consumed.set()
        elif kind == "done":
            data, exr = payload
            img = result.result_image(*self.film)
            mean = result.load_exr(img, exr, self.folder, *self.film)
            result.redraw(context)
            spp = (data.get("progress") or {}).get("spp")
            secs = (data.get("progress") or {}).get("seconds")
            self.final_state = "done"
            self.report({"INFO"}, f"Lucent: job {self.job_id} done, {spp} samples in {secs or 0:.1f} s; "
                                  f"the image is in '{result.IMAGE_NAME}' (mean {sum(mean) / 3:.4g})")
            return True
        elif kind in ("failed", "cancelled"):
            self.final_state = kind
            if kind == "failed":
                self.report({"ERROR"}, f"The render failed on the Lucent server: {payload.get('error') or 'no reason given'}")
            else:
                self.report({"WARNING"}, f"Lucent: job {self.job_id} cancelled")
            return True
        elif kind == "error":
            self.final_state = "error"
            client_module = settings.lucent_client()
            if isinstance(payload, (client_module.LucentError, client_module.AssetError, OSError)):
                self.report({"ERROR"}, messages.describe(payload, self.server))
            else:
                self._unexpected(payload)
            return True
        return False

    def _status(self, context, text):
        if bpy.app.background:
            print("Lucent:", text, flush=True)
        elif context.workspace is not None:
            context.workspace.status_text_set(text)

    def _progress(self, context, fraction):
        if not bpy.app.background and isinstance(fraction, (int, float)):
            context.window_manager.progress_update(max(0.0, min(1.0, fraction)) * 100)

    def _cleanup(self, context):
        LUCENT_OT_render._running = False
        if not self.keep:
            shutil.rmtree(self.folder, ignore_errors=True)
        if not bpy.app.background:
            if context.workspace is not None:
                context.workspace.status_text_set(None)
            context.window_manager.progress_end()

    def _result(self):
        return {"FINISHED"} if self.final_state == "done" else {"CANCELLED"}

    # -- blocking (background mode, scripts) ------------------------------------------------------------
    def execute(self, context):
        if LUCENT_OT_render._running:
            self.report({"ERROR"}, "A Lucent render is already running")
            return {"CANCELLED"}
        if not self._prepare(context):
            if not getattr(self, "keep", True) and getattr(self, "folder", None):
                shutil.rmtree(self.folder, ignore_errors=True)
            return {"CANCELLED"}
        LUCENT_OT_render._running = True
        try:
            over = [False]

            def post(kind, payload):
                if not over[0]:
                    over[0] = self._handle(context, kind, payload)

            self.runner = self._runner(context, post, partial_images=False)
            self.runner.run()
            if not over[0]:
                self.report({"ERROR"}, "Lucent: the job's event stream ended without a result")
        except Exception as e:
            self._unexpected(e)
            self.final_state = "error"
        finally:
            self._cleanup(context)
        return self._result()

    # -- modal (the UI) ---------------------------------------------------------------------------------
    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        if LUCENT_OT_render._running:
            self.report({"ERROR"}, "A Lucent render is already running")
            return {"CANCELLED"}
        if not self._prepare(context):
            if not self.keep:
                shutil.rmtree(self.folder, ignore_errors=True)
            return {"CANCELLED"}
        LUCENT_OT_render._running = True
        self.messages = queue.Queue()
        self.runner = self._runner(context, lambda kind, payload: self.messages.put((kind, payload)),
                                   partial_images=True)
        self.thread = threading.Thread(target=self.runner.run, name="lucent-job", daemon=True)
        self.thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self.timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        try:
            result.show(context, result.result_image(*self.film))
        except Exception:  # a screen without room for an editor: the image is in the datablock anyway
            pass
        self._status(context, "Lucent: exporting done, sending the scene (Esc cancels)")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        try:
            if event.type == "ESC" and event.value == "PRESS":
                self.runner.cancel()
                self._status(context, "Lucent: cancelling")
                return {"RUNNING_MODAL"}
            # Any timer (ours fires every 0.2 s) is a moment to take the runner's news.
            if event.type != "TIMER":
                return {"PASS_THROUGH"}
            while True:
                try:
                    kind, payload = self.messages.get_nowait()
                except queue.Empty:
                    break
                if self._handle(context, kind, payload):
                    return self._finish(context)
            if not self.thread.is_alive() and self.messages.empty():
                self.report({"ERROR"}, "Lucent: the job's event stream ended without a result")
                return self._finish(context)
        except Exception as e:
            self._unexpected(e)
            self.final_state = "error"
            self.runner.cancel()
            return self._finish(context)
        return {"PASS_THROUGH"}

    def _finish(self, context):
        context.window_manager.event_timer_remove(self.timer)
        self._cleanup(context)
        return self._result()

    def cancel(self, context):  # Blender ends the modal operator (file loaded, window closed)
        self.runner.cancel()
        context.window_manager.event_timer_remove(self.timer)
        self._cleanup(context)
