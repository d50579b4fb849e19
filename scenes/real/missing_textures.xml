<!-- A scene as it arrives from elsewhere: an environment map and BSDF textures whose files
     are not here (museum.exr, wood.png, ...), a normal map, a participating medium, a
     path tracer. None of them changes a hard shadow, so shadowcheck does not load them.
     Written for shadowcheck (issue 15 corpus). -->
<scene version="3.0.0">
    <integrator type="volpath">
        <integer name="max_depth" value="16"/>
    </integrator>

    <sensor type="perspective" id="camera">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="5, 4.5, 6" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="multijitter">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
            <string name="pixel_format" value="rgba"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap" id="sky">
        <string name="filename" value="textures/museum.exr"/>
        <float name="scale" value="0.5"/>
    </emitter>

    <emitter type="directional" id="sun">
        <vector name="direction" x="0.4" y="-1" z="-0.3"/>
        <rgb name="irradiance" value="3"/>
    </emitter>

    <texture type="bitmap" id="wood">
        <string name="filename" value="textures/wood.png"/>
    </texture>

    <bsdf type="twosided" id="floor_mat">
        <bsdf type="principled">
            <ref name="base_color" id="wood"/>
            <texture type="bitmap" name="roughness">
                <string name="filename" value="textures/wood_roughness.png"/>
            </texture>
        </bsdf>
    </bsdf>

    <bsdf type="normalmap" id="bumpy">
        <texture type="bitmap" name="normalmap">
            <string name="filename" value="textures/bumps_normal.png"/>
            <boolean name="raw" value="true"/>
        </texture>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
        </bsdf>
    </bsdf>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="floor_mat"/>
    </shape>

    <shape type="cube" id="crate">
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate y="1" angle="30"/>
            <translate y="0.5"/>
        </transform>
        <ref id="bumpy"/>
    </shape>

    <shape type="sphere" id="glass_ball">
        <point name="center" x="1.4" y="0.45" z="0.8"/>
        <float name="radius" value="0.45"/>
        <bsdf type="dielectric"/>
        <medium type="homogeneous" name="interior">
            <rgb name="albedo" value="0.9"/>
            <float name="scale" value="2"/>
        </medium>
    </shape>
</scene>
