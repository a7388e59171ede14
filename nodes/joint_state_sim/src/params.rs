//! The simulator's ROS 2 parameters.

use rcp_common::params::{NodeParams, ParamError};
use serde::{Deserialize, Serialize};

use crate::world::{CameraModel, DriftModel};

/// Rates take effect at start; drift, camera (field of view, resolution, JPEG quality) and grasp settings apply
/// while running.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Physics and `/joint_states` rate (simulated time).
    pub rate_hz: f64,
    /// Simulated seconds per real second; other than 1 publishes `/clock`.
    pub time_scale: f64,
    pub tf_rate_hz: f64,
    pub odom_rate_hz: f64,
    pub detection_rate_hz: f64,
    /// Dead-reckoning error: the estimate overshoots distances by this fraction.
    pub odom_scale_error: f64,
    /// Dead-reckoning heading error per metre walked.
    pub odom_yaw_drift_rad_per_m: f64,
    /// Growth of the position uncertainty per metre walked (reported in `/odom`'s covariance).
    pub odom_sigma_per_m: f64,
    pub odom_sigma_initial_m: f64,
    pub camera_hfov_deg: f64,
    pub camera_vfov_deg: f64,
    pub camera_range_m: f64,
    pub camera_width_px: i64,
    pub camera_height_px: i64,
    /// Rate of the rendered picture on `/camera/image/compressed` (simulated time); 0 switches it off.
    pub camera_rate_hz: f64,
    /// JPEG quality of the picture, 1..=100.
    pub camera_jpeg_quality: i64,
    /// A closing hand holds an object whose grasp point is this close.
    pub grasp_capture_radius_m: f64,
    /// URDF file; empty: the embedded config/hoap3.urdf.
    pub urdf_path: String,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            rate_hz: 200.0,
            time_scale: 1.0,
            tf_rate_hz: 50.0,
            odom_rate_hz: 50.0,
            detection_rate_hz: 10.0,
            odom_scale_error: 0.03,
            odom_yaw_drift_rad_per_m: 0.02,
            odom_sigma_per_m: 0.05,
            odom_sigma_initial_m: 0.01,
            camera_hfov_deg: 60.0,
            camera_vfov_deg: 45.0,
            camera_range_m: 1.5,
            camera_width_px: 320,
            camera_height_px: 240,
            camera_rate_hz: 10.0,
            camera_jpeg_quality: 80,
            grasp_capture_radius_m: 0.04,
            urdf_path: String::new(),
        }
    }
}

impl NodeParams for SimParams {
    fn validate(&self) -> Result<(), ParamError> {
        ParamError::check_range("rate_hz", self.rate_hz, 10.0, 5000.0)?;
        ParamError::check_range("time_scale", self.time_scale, 0.01, 1000.0)?;
        for (name, v) in [("tf_rate_hz", self.tf_rate_hz), ("odom_rate_hz", self.odom_rate_hz), ("detection_rate_hz", self.detection_rate_hz)] {
            ParamError::check_range(name, v, 0.1, self.rate_hz)?;
        }
        ParamError::check_range("odom_scale_error", self.odom_scale_error, -0.5, 0.5)?;
        ParamError::check_range("odom_yaw_drift_rad_per_m", self.odom_yaw_drift_rad_per_m, -1.0, 1.0)?;
        ParamError::check_range("odom_sigma_per_m", self.odom_sigma_per_m, 0.0, 10.0)?;
        ParamError::check_range("odom_sigma_initial_m", self.odom_sigma_initial_m, 0.0, 10.0)?;
        ParamError::check_range("camera_hfov_deg", self.camera_hfov_deg, 1.0, 170.0)?;
        ParamError::check_range("camera_vfov_deg", self.camera_vfov_deg, 1.0, 170.0)?;
        ParamError::check_range("camera_range_m", self.camera_range_m, 0.1, 100.0)?;
        ParamError::check_range("camera_width_px", self.camera_width_px as f64, 16.0, 4096.0)?;
        ParamError::check_range("camera_height_px", self.camera_height_px as f64, 16.0, 4096.0)?;
        ParamError::check_range("camera_rate_hz", self.camera_rate_hz, 0.0, self.rate_hz)?;
        ParamError::check_range("camera_jpeg_quality", self.camera_jpeg_quality as f64, 1.0, 100.0)?;
        ParamError::check_range("grasp_capture_radius_m", self.grasp_capture_radius_m, 0.001, 0.5)?;
        Ok(())
    }
}

impl SimParams {
    pub fn drift(&self) -> DriftModel {
        DriftModel {
            scale_error: self.odom_scale_error,
            yaw_drift_rad_per_m: self.odom_yaw_drift_rad_per_m,
            sigma_per_m: self.odom_sigma_per_m,
            sigma_initial_m: self.odom_sigma_initial_m,
        }
    }

    pub fn camera(&self) -> CameraModel {
        CameraModel {
            hfov_rad: self.camera_hfov_deg.to_radians(),
            vfov_rad: self.camera_vfov_deg.to_radians(),
            range_m: self.camera_range_m,
            width_px: self.camera_width_px as u32,
            height_px: self.camera_height_px as u32,
        }
    }
}
