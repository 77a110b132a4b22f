<scene version="3.0.0">
  <integrator type="path"><integer name="max_depth" value="3"/><integer name="rr_depth" value="100"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="42.0"/><string name="fov_axis" value="y"/>
    <transform name="to_world"><lookat origin="0.0,1.1,2.9" target="0.0,0.35,0.0" up="0.0,1.0,0.0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="64"/></sampler>
    <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/>
      <rfilter type="box"/><string name="pixel_format" value="rgb"/></film>
  </sensor>
  <shape type="ply"><string name="filename" value="floor.ply"/><boolean name="face_normals" value="true"/><bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="checker.png"/><string name="wrap_mode" value="repeat"/><string name="filter_type" value="bilinear"/><transform name="to_uv"><matrix value="2.0 0.0 0 0.0  -0.0 2.0 0 0.0  0 0 1 0  0 0 0 1"/></transform></texture></bsdf></bsdf></shape>
  <shape type="ply"><string name="filename" value="box.ply"/><boolean name="face_normals" value="true"/><bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="stripes.jpg"/><string name="wrap_mode" value="mirror"/><string name="filter_type" value="bilinear"/><transform name="to_uv"><matrix value="1.433004733688409 0.4432803099920093 0 0.1  -0.4432803099920093 1.433004733688409 0 -0.05  0 0 1 0  0 0 0 1"/></transform></texture></bsdf></bsdf></shape>
  <shape type="ply"><string name="filename" value="wall.ply"/><boolean name="face_normals" value="true"/><bsdf type="twosided"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="checker.png"/><string name="wrap_mode" value="clamp"/><string name="filter_type" value="bilinear"/><transform name="to_uv"><matrix value="1.5 0.0 0 -0.25  -0.0 1.5 0 -0.25  0 0 1 0  0 0 0 1"/></transform></texture></bsdf></bsdf></shape>
  <shape type="ply"><string name="filename" value="light.ply"/><boolean name="face_normals" value="true"/><bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf></bsdf><emitter type="area"><rgb name="radiance" value="12.0"/></emitter></shape>
</scene>
