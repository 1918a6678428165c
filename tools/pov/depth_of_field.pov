// depth_of_field.pov — POV-Ray 3.7 version of scenes/depth_of_field.toml (its thin lens as POV-Ray's focal_blur).
// Render:  povray +Idepth_of_field.pov +W320 +H240 -A +WT2 -D -GA +FN8 File_Gamma=srgb Declare=BLUR=64
// Conventions as ../shared/bench/showcase.pov: linear lighting (assumed_gamma 1), the right-handed camera through
// `right -x*aspect`, so coordinates are gpurt's as they stand and the image has gpurt's orientation.
// BLUR (default 64): blur_samples, the rays a pixel (POV-Ray's focal blur samples the lens itself, AA aside);
// CONFIDENCE and VARIANCE (defaults 0.9 and 1/128, POV-Ray's): when it may stop early.
// APERTURE_SCALE (default 4): POV-Ray's `aperture` against gpurt's lens radius `aperture` (0.15), measured: against
// gpurt at 256 spp (POV-Ray 256 blur samples, all taken) the PSNR peaks at 4 (46.5 dB; 3.9: 46.2, 4.1: 45.7,
// 2, the lens's diameter: 28.7).

#version 3.7;
#ifndef (BLUR) #declare BLUR = 64; #end
#ifndef (CONFIDENCE) #declare CONFIDENCE = 0.9; #end
#ifndef (VARIANCE) #declare VARIANCE = 1 / 128; #end
#ifndef (APERTURE_SCALE) #declare APERTURE_SCALE = 4; #end

global_settings { assumed_gamma 1.0 max_trace_level 11 ambient_light rgb <1, 1, 1> }

#declare Eye = <0, 1, -5>;
#declare Target = <0, 0.6, 0>;
camera {
  perspective
  location Eye
  up y
  right -x * image_width / image_height
  angle 2 * degrees(atan(tan(radians(20)) * image_width / image_height))
  look_at Target
  // gpurt's focus_distance 5.5 is along the view: the plane in focus passes through this point.
  focal_point Eye + 5.5 * vnormalize(Target - Eye)
  aperture 0.15 * APERTURE_SCALE
  blur_samples BLUR
  confidence CONFIDENCE
  variance VARIANCE
}

background { rgb <0.05, 0.05, 0.1> }

light_source { <-4, 6, -5> color rgb <1, 1, 1> }

// The floor's colour 0.9 times its texture, as a factor on ka and kd (it has no highlight).
#declare F_Floor = finish { ambient 0.1 * 0.9 diffuse 0.8 * 0.9 brilliance 1 phong 0 specular 0 reflection 0 }
#declare F_Phong = finish { ambient 0.1 diffuse 0.8 brilliance 1 phong 0.5 phong_size 32 specular 0 reflection 0 }
#declare F_Gold = finish { ambient 0.1 diffuse 0.8 brilliance 1 phong 0.6 phong_size 64 specular 0 reflection 0 }

// The checker floor, gpurt's planar mapping of a plane facing +y: u along -x, v along +z, repeating every 4 units
// (uv_scale 0.25), the image's bottom-left corner at the origin; bilinear as gpurt's finest level.
plane {
  y, 0
  texture {
    pigment {
      image_map { png "../../scenes/textures/checker.png" gamma srgb map_type 0 interpolate 2 }
      scale <-1, 1, 1> rotate 90 * x scale 4
    }
    finish { F_Floor }
  }
}

sphere { <-1.6, 0.5, -2.0>, 0.5 texture { pigment { rgb <0.85, 0.2, 0.15> } finish { F_Phong } } }
sphere { <-0.5, 0.5, -0.5>, 0.5 texture { pigment { rgb <0.2, 0.35, 0.85> } finish { F_Phong } } }
sphere { <0.6, 0.5, 0.5>, 0.5 texture { pigment { rgb <0.9, 0.7, 0.2> } finish { F_Gold } } }
sphere { <1.7, 0.5, 3.0>, 0.5 texture { pigment { rgb <0.85, 0.2, 0.15> } finish { F_Phong } } }
sphere { <2.8, 0.5, 7.0>, 0.5 texture { pigment { rgb <0.2, 0.35, 0.85> } finish { F_Phong } } }
