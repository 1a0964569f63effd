// Configuration for the glTF Transform CLI (`--config`): every extension the CLI knows, plus
// extrutool's, with the IO set up so extrutool's map links survive every command.
//
//   gltf-transform optimize in.glb out.glb --config js/gltf-transform/gltf-transform.config.mjs
//
// The CLI assigns this object over its default configuration, so the Draco and meshopt
// dependencies it provides stay as they are.

import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { ExtrutoolExtrusion, withExtrutool } from './src/index.mjs';

export default {
	extensions: [...ALL_EXTENSIONS, ExtrutoolExtrusion],
	onProgramReady: ({ io }) => {
		withExtrutool(io);
	},
};
