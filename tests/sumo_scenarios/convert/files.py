"""Dataset files that the tests write themselves: tiny inD, highD, NGSIM and SMARTS inputs whose
conversion can be worked out by hand. Everything is in the published column layouts.
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

LANELET2_EXAMPLE_MAP = Path("/work/shared/data/lanelet2_example/mapping_example.osm")
LANELET2_EXAMPLE_ORIGIN = (49.0, 8.4)
"""Lanelet2's own examples load mapping_example.osm with lanelet2.io.Origin(49, 8.4)."""
IND_RATE_HZ = 25.0
ROAD_LANE_Y_M = 1.6
"""The test road (conftest.road_net) runs along x with an eastbound lane centred at y = -1.6 and a
westbound one at y = +1.6, each 3.2 m wide."""


@dataclass
class IndTrack:
    """One inD track: per-frame arrays and its tracksMeta entries (heading in degrees, [0, 360))."""

    track_id: int
    cls: str
    frames: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading_deg: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    length: float
    width: float


def straight_track(track_id: int, cls: str, frames, x0: float, y0: float, vx: float, vy: float,
                   length: float, width: float) -> IndTrack:
    frames = np.asarray(list(frames))
    t = frames / IND_RATE_HZ
    heading = np.degrees(np.arctan2(vy, vx)) % 360.0
    n = len(frames)
    return IndTrack(track_id, cls, frames, x0 + vx * t, y0 + vy * t, np.full(n, heading),
                    np.full(n, vx), np.full(n, vy), length, width)


def standard_ind_tracks() -> list[IndTrack]:
    """A car whose speed and heading vary (heading swinging across 0/360 degrees), a follower, a
    pedestrian and a bicycle without a size, and a truck_bus whose track has a gap (frames 100-129)."""
    frames = np.arange(0, 250)
    t = frames / IND_RATE_HZ
    speed = 8.0 + 0.4 * t  # 8 -> 12 m/s
    x = 8.0 * t + 0.2 * t**2
    swing = 3.0 * np.sin(t)  # degrees about east: 357..3, written in [0, 360) as inD does
    car = IndTrack(0, "car", frames, x, -ROAD_LANE_Y_M + 0.05 * np.sin(t), swing % 360.0,
                   speed * np.cos(np.radians(swing)), speed * np.sin(np.radians(swing)), 4.6, 1.9)
    follower = straight_track(1, "car", frames, -20.0, -ROAD_LANE_Y_M, 10.0, 0.0, 4.2, 1.8)
    walker = straight_track(2, "pedestrian", range(0, 200), 30.0, -6.0, 0.0, 1.4, 0.0, 0.0)
    cyclist = straight_track(3, "bicycle", range(20, 220), 0.0, -4.5, 5.0, 0.0, 0.0, 0.0)
    gap = np.concatenate([np.arange(0, 100), np.arange(130, 250)])
    truck = straight_track(4, "truck_bus", gap, 150.0, ROAD_LANE_Y_M, -8.0, 0.0, 10.0, 2.5)
    return [car, follower, walker, cyclist, truck]


def ind_recording_meta(**overrides) -> dict:
    row = dict(recordingId=7, locationId=1, frameRate=IND_RATE_HZ, speedLimit=13.89, weekday="monday",
               startTime="", duration=10.0, numTracks=5, numVehicles=3, numVRUs=2, latLocation=50.78,
               lonLocation=6.06, xUtmOrigin=295000.0, yUtmOrigin=5627000.0, orthoPxToMeter=0.0126)
    row.update(overrides)
    return row


def write_ind(directory: Path, tracks: list[IndTrack], prefix: str = "07", **meta) -> Path:
    """Write NN_recordingMeta.csv, NN_tracksMeta.csv and NN_tracks.csv; return the prefix path."""
    directory.mkdir(parents=True, exist_ok=True)
    rec = ind_recording_meta(**meta)
    rows, metas = [], []
    for tr in tracks:
        n = len(tr.frames)
        rows.append(pd.DataFrame({
            "recordingId": rec["recordingId"], "trackId": tr.track_id, "frame": tr.frames,
            "trackLifetime": tr.frames - tr.frames[0], "xCenter": tr.x, "yCenter": tr.y,
            "heading": tr.heading_deg, "width": tr.width, "length": tr.length, "xVelocity": tr.vx,
            "yVelocity": tr.vy, "xAcceleration": np.zeros(n), "yAcceleration": np.zeros(n),
            "lonVelocity": np.hypot(tr.vx, tr.vy), "latVelocity": np.zeros(n),
            "lonAcceleration": np.zeros(n), "latAcceleration": np.zeros(n),
        }))
        metas.append({"recordingId": rec["recordingId"], "trackId": tr.track_id,
                      "initialFrame": int(tr.frames[0]), "finalFrame": int(tr.frames[-1]), "numFrames": n,
                      "width": tr.width, "length": tr.length, "class": tr.cls})
    base = directory / prefix
    pd.DataFrame([rec]).to_csv(f"{base}_recordingMeta.csv", index=False)
    pd.DataFrame(metas).to_csv(f"{base}_tracksMeta.csv", index=False)
    pd.concat(rows).to_csv(f"{base}_tracks.csv", index=False)
    return base


HIGHD_UPPER_M = (8.5, 12.3, 16.0, 19.6)
HIGHD_LOWER_M = (21.0, 24.6, 28.3, 32.1)
"""Image y of the lane markings of a three-lane-per-direction highD road."""


def write_highd(directory: Path, prefix: str = "01", seconds: float = 12.0) -> Path:
    """Two vehicles per lane in both directions (x, y = the box's top-left corner, y down), one truck."""
    directory.mkdir(parents=True, exist_ok=True)
    frames = np.arange(1, int(seconds * 25) + 1)
    t = (frames - 1) / 25.0
    rows, metas = [], []
    tid = 1
    for direction, marks, vx, x0 in ((1, HIGHD_UPPER_M, -30.0, 380.0), (2, HIGHD_LOWER_M, 25.0, 20.0)):
        for lane, (y0, y1) in enumerate(zip(marks[:-1], marks[1:], strict=False)):
            for k in range(2):
                length, width, cls = (12.0, 2.5, "Truck") if (direction, lane, k) == (2, 2, 0) else (4.5, 1.9, "Car")
                wobble = 0.3 * np.sin(t + tid)  # drifting within the lane
                centre_x = x0 + vx * t - np.sign(vx) * 30.0 * k
                centre_y = (y0 + y1) / 2 + wobble
                rows.append(pd.DataFrame({
                    "frame": frames, "id": tid, "x": centre_x - length / 2, "y": centre_y - width / 2,
                    "width": length, "height": width, "xVelocity": vx, "yVelocity": 0.3 * np.cos(t + tid),
                    "xAcceleration": 0.0, "yAcceleration": -0.3 * np.sin(t + tid), "laneId": lane + 2,
                }))
                metas.append({"id": tid, "width": length, "height": width, "initialFrame": 1,
                              "finalFrame": int(frames[-1]), "numFrames": len(frames), "class": cls,
                              "drivingDirection": direction})
                tid += 1
    base = directory / prefix
    pd.DataFrame([{"id": 1, "frameRate": 25, "locationId": 2, "speedLimit": -1, "month": "09", "weekDay": "Tue",
                   "startTime": "08:38", "duration": seconds, "totalDrivenDistance": 0, "totalDrivenTime": 0,
                   "numVehicles": tid - 1, "numCars": tid - 2, "numTrucks": 1,
                   "upperLaneMarkings": ";".join(map(str, HIGHD_UPPER_M)),
                   "lowerLaneMarkings": ";".join(map(str, HIGHD_LOWER_M))}]).to_csv(f"{base}_recordingMeta.csv", index=False)
    pd.DataFrame(metas).to_csv(f"{base}_tracksMeta.csv", index=False)
    pd.concat(rows).to_csv(f"{base}_tracks.csv", index=False)
    return base


NGSIM_COLUMNS = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
                 "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "Preceding",
                 "Following", "Space_Headway", "Time_Headway", "Location"]


def write_ngsim(path: Path, vehicles: list[dict]) -> Path:
    """An NGSIM CSV in feet: each vehicle ``{id, cls, local_x_ft, y0_ft, v_ftps, length_ft, width_ft,
    frames}`` drives straight along Local_Y (its front) at ``local_x_ft`` from the left edge."""
    rows = []
    for v in vehicles:
        frames = np.asarray(v["frames"])
        t = (frames - frames[0]) * 0.1
        n = len(frames)
        rows.append(pd.DataFrame({
            "Vehicle_ID": v["id"], "Frame_ID": frames, "Total_Frames": n,
            "Global_Time": 1113433135300 + frames * 100, "Local_X": v["local_x_ft"],
            "Local_Y": v["y0_ft"] + v["v_ftps"] * t, "Global_X": 6042842.0, "Global_Y": 2133664.0,
            "v_length": v["length_ft"], "v_Width": v["width_ft"], "v_Class": v["cls"], "v_Vel": v["v_ftps"],
            "v_Acc": 0.0, "Lane_ID": 1, "Preceding": 0, "Following": 0, "Space_Headway": 0.0,
            "Time_Headway": 0.0, "Location": "us-101",
        }))
    pd.concat(rows)[NGSIM_COLUMNS].to_csv(path, index=False)
    return path


def write_shf(path: Path, vehicles: list[tuple], trajectory: list[tuple]) -> Path:
    """A SMARTS history with the Vehicle(id, type, length, width, height, is_ego_vehicle) and
    Trajectory(vehicle_id, sim_time, position_x, position_y, heading_rad, speed, lane_id) rows given."""
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE Vehicle (id INTEGER PRIMARY KEY, type INTEGER NOT NULL, length REAL, width REAL, "
               "height REAL, is_ego_vehicle INTEGER DEFAULT 0) WITHOUT ROWID")
    db.execute("CREATE TABLE Trajectory (vehicle_id INTEGER NOT NULL, sim_time REAL NOT NULL, position_x REAL "
               "NOT NULL, position_y REAL NOT NULL, heading_rad REAL NOT NULL, speed REAL DEFAULT 0.0, lane_id "
               "INTEGER DEFAULT 0, PRIMARY KEY (vehicle_id, sim_time)) WITHOUT ROWID")
    db.executemany("INSERT INTO Vehicle VALUES (?, ?, ?, ?, ?, ?)", vehicles)
    db.executemany("INSERT INTO Trajectory VALUES (?, ?, ?, ?, ?, ?, ?)", trajectory)
    db.commit()
    db.close()
    return path
